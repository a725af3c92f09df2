"""Multimodality census: where a policy's sampled plans fall relative to each expert's own actions.

    diffuseloco diagnose modes checkpoints/go1_walk.onnx --experts trot,pace --resets 6 --draws 30

Two kinds of window, both on held-out resets (seeds far from any the collector draws):

- **start**: the padded history of tick 0, standing. Every expert is reset from the same seed and
  dynamics, so all see the same history; their next n actions (the window's training target) differ
  by gait. A multimodal policy samples plans near several experts; a collapsed one samples one
  expert's plan, or a blend between them.
- **mid**: the history of tick T of expert E's own rollout. The history already shows E's gait; the
  plans should continue E's next actions.

Per draw: the L2 distance (radians, over the whole n × 12 plan) to each reference plan, the nearest
expert, whether it is "near" (closer than `near_fraction` × the smallest distance between two
experts' reference plans of that window) and, with two or more experts, the projection λ on the
segment from the first expert's plan (λ 0) to the second's (λ 1).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from sim.evaluation.policies import SequencePolicy
from sim.evaluation.suites import DEFAULT_HEIGHT, EVAL_RANGES
from sim.randomization import sample_dynamics

# Reset seeds of the census: the collector seeds env.reset with integers below 2**31 drawn from
# per-shard generators, and evaluation uses seed * 1000 + ...; this block is used by neither.
CENSUS_SEED_BASE = 3_000_000_000


@dataclass(frozen=True)
class ModeCensusConfig:
    """What to sample. Goals are (vx, yaw_rate, height)."""

    experts: tuple[str, ...] = ("trot", "pace")
    goals: tuple[tuple[float, float, float], ...] = (
        (0.3, 0.0, DEFAULT_HEIGHT),
        (0.5, 0.0, DEFAULT_HEIGHT),
        (0.7, 0.0, DEFAULT_HEIGHT),
        (0.3, 0.3, DEFAULT_HEIGHT),
    )
    resets: int = 6
    draws: int = 30
    mid_ticks: tuple[int, ...] = (60, 160)  # ticks of an expert's rollout for the mid windows
    near_fraction: float = 1.0 / 3.0  # "near": within a third of the two experts' separation
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.experts:
            raise ValueError("`experts` must name at least one expert.")
        if self.resets < 1 or self.draws < 1:
            raise ValueError(f"`resets` and `draws` must be >= 1. Got {self.resets}, {self.draws}.")
        if not 0.0 < self.near_fraction < 1.0:
            raise ValueError(f"`near_fraction` must lie in (0, 1). Got {self.near_fraction}.")
        if any(t < 1 for t in self.mid_ticks):
            raise ValueError(f"`mid_ticks` must be >= 1. Got {self.mid_ticks}.")


# --------------------------------------------------------------------------- pure math
def plan_distances(plans: np.ndarray, references: np.ndarray) -> np.ndarray:
    """(D, n, a) sampled plans, (E, n, a) reference plans -> (D, E) L2 distances."""
    p = np.asarray(plans, dtype=np.float64).reshape(len(plans), -1)
    r = np.asarray(references, dtype=np.float64).reshape(len(references), -1)
    return np.linalg.norm(p[:, None, :] - r[None, :, :], axis=-1)


def segment_projection(plans: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(D,) λ of each plan projected on the line start (λ 0) -> end (λ 1); not clipped."""
    p = np.asarray(plans, dtype=np.float64).reshape(len(plans), -1)
    a = np.asarray(start, dtype=np.float64).reshape(-1)
    d = np.asarray(end, dtype=np.float64).reshape(-1) - a
    denom = float(d @ d)
    if denom <= 0.0:
        raise ValueError("`start` and `end` must differ to define a segment.")
    return (p - a) @ d / denom


def reference_separation(references: np.ndarray) -> float:
    """Smallest L2 distance between two reference plans (inf with one reference)."""
    r = np.asarray(references, dtype=np.float64).reshape(len(references), -1)
    if len(r) < 2:
        return float("inf")
    d = np.linalg.norm(r[:, None] - r[None, :], axis=-1)
    return float(d[~np.eye(len(r), dtype=bool)].min())


def classify_draws(
    distances: np.ndarray, separation: float, near_fraction: float
) -> tuple[np.ndarray, np.ndarray]:
    """(D, E) distances -> (nearest expert index (D,), near flag (D,))."""
    nearest = np.argmin(distances, axis=1)
    near = distances[np.arange(len(distances)), nearest] < near_fraction * separation
    return nearest, near


def summarize(
    nearest: np.ndarray, near: np.ndarray, names: Sequence[str], lam: np.ndarray | None = None
) -> dict:
    """Shares of draws near each expert and between them; λ statistics when given."""
    total = max(1, len(nearest))
    out: dict = {
        "draws": int(len(nearest)),
        "near_share": {
            n: float(np.sum(near & (nearest == i)) / total) for i, n in enumerate(names)
        },
        "nearest_share": {n: float(np.sum(nearest == i) / total) for i, n in enumerate(names)},
        "between_share": float(np.sum(~near) / total),
    }
    if lam is not None and len(lam):
        out["lambda"] = {
            "mean": float(np.mean(lam)),
            "std": float(np.std(lam)),
            "min": float(np.min(lam)),
            "max": float(np.max(lam)),
        }
    return out


# --------------------------------------------------------------------------- simulation
@dataclass
class Window:
    """One census window: the history the policy sees and each expert's reference plan."""

    kind: str  # "start" or "mid"
    goal: tuple[float, float, float]
    reset: int
    source: str | None  # the expert whose rollout wrote the history (mid windows)
    tick: int
    history: tuple[np.ndarray, np.ndarray, np.ndarray]  # states, prev actions, goals
    references: dict[str, np.ndarray] = field(default_factory=dict)  # expert -> (n, 12)


def expert_windows(
    env,
    expert_name: str,
    goal: np.ndarray,
    reset_seed: int,
    dynamics,
    ticks: Sequence[int],
    history: int,
    horizon: int,
) -> dict[int, tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]]:
    """Roll expert `expert_name` out from a reset; for each T in `ticks`, the history ending at
    token T = (s_T, a_{T-1}) and the expert's actions a_{T+1} .. a_{T+n} (that window's target)."""
    from sim.experts import EXPERTS
    from sim.history import ProprioHistory

    expert = EXPERTS[expert_name]()
    obs = env.reset(seed=reset_seed, dynamics=dynamics)
    expert.reset(env.truth())
    buf = ProprioHistory(history)
    wanted = sorted(set(ticks))
    last = wanted[-1] + horizon
    saved: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    actions: list[np.ndarray] = []
    prev = None
    for tick in range(last + 1):
        buf.push(obs.state, prev, goal)
        if tick in wanted:
            saved[tick] = buf.arrays()
        action = expert.act(env.truth(), goal)
        actions.append(action)
        obs = env.step(action)
        prev = action
        if obs.fallen:
            break
    out = {}
    for t in wanted:
        if t in saved and t + horizon < len(actions):
            out[t] = (saved[t], np.asarray(actions[t + 1 : t + 1 + horizon]))
    return out


def build_windows(env, cfg: ModeCensusConfig, history: int, horizon: int) -> list[Window]:
    windows: list[Window] = []
    for gi, goal in enumerate(cfg.goals):
        g = np.asarray(goal, dtype=np.float64)
        for r in range(cfg.resets):
            seed = CENSUS_SEED_BASE + cfg.seed * 100_000 + gi * 1_000 + r
            rng = np.random.default_rng(np.random.SeedSequence((seed,)))
            dyn = sample_dynamics(rng, EVAL_RANGES)
            per_expert = {
                e: expert_windows(env, e, g, seed, dyn, (0, *cfg.mid_ticks), history, horizon)
                for e in cfg.experts
            }
            start_refs = {e: w[0][1] for e, w in per_expert.items() if 0 in w}
            if len(start_refs) == len(cfg.experts):
                hist = per_expert[cfg.experts[0]][0][0]
                windows.append(Window("start", tuple(goal), r, None, 0, hist, start_refs))
            for e, w in per_expert.items():
                for t in cfg.mid_ticks:
                    if t in w:
                        windows.append(Window("mid", tuple(goal), r, e, t, w[t][0], {e: w[t][1]}))
    return windows


def sample_plans(policy: SequencePolicy, window: Window, draws: int) -> np.ndarray:
    """(draws, n, 12): the policy called `draws` times on the same history (its own noise)."""
    states, actions, goals = window.history
    return np.stack([np.asarray(policy(states, actions, goals)) for _ in range(draws)])


def run_census(policy: SequencePolicy, cfg: ModeCensusConfig, env=None) -> dict:
    """The whole census; returns the JSON-ready report."""
    from sim.env import EnvConfig, Go1Env

    env = env or Go1Env(EnvConfig())
    windows = build_windows(env, cfg, policy.history, policy.horizon)
    names = list(cfg.experts)
    start_rows, mid_rows = [], []
    for w in windows:
        plans = sample_plans(policy, w, cfg.draws)
        if w.kind == "start":
            refs = np.stack([w.references[e] for e in names])
            dist = plan_distances(plans, refs)
            sep = reference_separation(refs)
            nearest, near = classify_draws(dist, sep, cfg.near_fraction)
            lam = segment_projection(plans, refs[0], refs[1]) if len(names) > 1 else None
            start_rows.append(
                {
                    "goal": list(w.goal),
                    "reset": w.reset,
                    "separation": sep,
                    "nearest": nearest.tolist(),
                    "near": near.tolist(),
                    "lambda": None if lam is None else lam.tolist(),
                    "distances": dist.tolist(),
                }
            )
        else:
            ref = w.references[w.source]
            dist = plan_distances(plans, ref[None])[:, 0]
            mid_rows.append(
                {
                    "goal": list(w.goal),
                    "reset": w.reset,
                    "source": w.source,
                    "tick": w.tick,
                    "distances": dist.tolist(),
                }
            )
    return {
        "config": asdict(cfg),
        "start": {"summary": _start_summary(start_rows, names, cfg), "windows": start_rows},
        "mid": {"summary": _mid_summary(mid_rows, start_rows, names, cfg), "windows": mid_rows},
    }


def _start_summary(rows: list[dict], names: list[str], cfg: ModeCensusConfig) -> dict:
    def pooled(sel: list[dict]) -> dict:
        if not sel:
            return {}
        nearest = np.concatenate([np.asarray(r["nearest"]) for r in sel])
        near = np.concatenate([np.asarray(r["near"], dtype=bool) for r in sel])
        lam = (
            np.concatenate([np.asarray(r["lambda"]) for r in sel])
            if sel[0]["lambda"] is not None
            else None
        )
        return summarize(nearest, near, names, lam)

    out = {"all": pooled(rows)}
    # Plans per reset: a policy that picks one expert per reset but never mixes within one would
    # show here as near shares of 0 or 1 per reset.
    out["per_goal"] = {
        json.dumps(list(g)): pooled([r for r in rows if tuple(r["goal"]) == tuple(g)])
        for g in cfg.goals
    }
    return out


def _mid_summary(
    rows: list[dict], start_rows: list[dict], names: list[str], cfg: ModeCensusConfig
) -> dict:
    if not rows:
        return {}
    seps = [r["separation"] for r in start_rows if np.isfinite(r["separation"])]
    scale = float(np.median(seps)) if seps else float("nan")
    out = {"start_separation_median": scale}
    for e in names:
        d = np.concatenate([np.asarray(r["distances"]) for r in rows if r["source"] == e])
        out[e] = {
            "draws": int(d.size),
            "distance_median": float(np.median(d)),
            "distance_p90": float(np.percentile(d, 90)),
            "near_share": float(np.mean(d < cfg.near_fraction * scale))
            if np.isfinite(scale)
            else None,
        }
    return out


def format_report(report: dict) -> str:
    """A few lines for the terminal."""
    lines = []
    s = report["start"]["summary"].get("all", {})
    if s:
        near = ", ".join(f"{k} {v:.0%}" for k, v in s["near_share"].items())
        lam = s.get("lambda")
        lam_txt = f"; λ {lam['mean']:.2f} ± {lam['std']:.2f} [{lam['min']:.2f}, {lam['max']:.2f}]"
        lines.append(
            f"start windows: {s['draws']} draws, near {near}, between {s['between_share']:.0%}"
            + (lam_txt if lam else "")
        )
        for g, p in report["start"]["summary"]["per_goal"].items():
            if p:
                near = ", ".join(f"{k} {v:.0%}" for k, v in p["near_share"].items())
                lines.append(f"  goal {g}: near {near}, between {p['between_share']:.0%}")
    m = report["mid"]["summary"]
    for e, v in m.items():
        if isinstance(v, dict):
            lines.append(
                f"mid windows of {e}: median distance {v['distance_median']:.3f} rad, "
                f"near its own next actions {v['near_share']:.0%}"
            )
    return "\n".join(lines)


def plot_report(report: dict, path: str | Path) -> Path:
    """Histogram of λ (two or more experts) or of the nearest distances, start windows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = report["config"]["experts"]
    rows = report["start"]["windows"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    if rows and rows[0]["lambda"] is not None:
        lam = np.concatenate([r["lambda"] for r in rows])
        axes[0].hist(lam, bins=np.linspace(-0.5, 1.5, 41), color="tab:blue")
        for x, n in ((0.0, names[0]), (1.0, names[1])):
            axes[0].axvline(x, color="black", lw=1)
            axes[0].text(x, axes[0].get_ylim()[1] * 0.92, f" {n}", fontsize=9)
        axes[0].set_xlabel(f"λ: start plan projected {names[0]} (0) → {names[1]} (1)")
        axes[0].set_ylabel("draws")
    shares = report["start"]["summary"].get("all", {}).get("near_share", {})
    between = report["start"]["summary"].get("all", {}).get("between_share", 0.0)
    labels = [*shares.keys(), "between"]
    axes[1].bar(labels, [*shares.values(), between], color="tab:gray")
    axes[1].set_ylim(0, 1)
    axes[1].set_ylabel("share of start draws")
    fig.suptitle("start-plan census")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
