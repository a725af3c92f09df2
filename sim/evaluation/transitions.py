"""The `transitions` suite (paper Fig. 5 and its appendix): goal schedules, judged per segment.

    diffuseloco eval --policy checkpoint:checkpoints/go1_walk.onnx --suite transitions --trials 5 \
        --plots results/eval/transitions_plots

Each trial runs a whole `GoalSchedule` (stop and go, forward → turn → forward, slow → fast → slow).
Per segment: E_v over its steady part (after `settle` s), its gait from the foot contacts, the mean
speed (a stop segment should stand); per trial: the gait switches between consecutive walking
segments (a stop in between may change the gait: the paper's trot → stop → pace) and inside them.
Gait tallies and switches count completed segments only (a fall's segment keeps its gait in the
per-trial record, for the plot).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from protocol.spaces import is_stop_goal
from sim.evaluation import metrics
from sim.evaluation.rollout import Trial
from sim.evaluation.suites import GoalSchedule

SETTLE = 1.5  # s into a segment before its steady part starts
GAIT_COLORS = {
    "trot": "tab:blue",
    "pace": "tab:orange",
    "bound": "tab:green",
    "pronk": "tab:purple",
    "stand": "lightgray",
}


def segment_metrics(trial: Trial, schedule: GoalSchedule, settle: float = SETTLE) -> list[dict]:
    """One dict per segment of `schedule` for a trial that ran it (possibly cut by a fall)."""
    rows = []
    for (start, end), (_, goal) in zip(schedule.boundaries(), schedule.segments, strict=True):
        sel = (trial.time > start + settle) & (trial.time <= end)
        stop = bool(is_stop_goal(goal))
        quantity = metrics.tracked_quantity(np.asarray(goal))
        measured = trial.vx if quantity == "vx" else trial.yaw_rate
        col = 0 if quantity == "vx" else 1
        reached = bool(sel.any()) and not bool(trial.fallen[trial.time <= end].any())
        row = {
            "goal": dict(zip(("vx", "yaw_rate", "height"), map(float, goal), strict=True)),
            "start_s": start,
            "end_s": end,
            "stop": stop,
            "completed": reached,
            "ev_pct": None,
            "mean_vx": None,
            "mean_yaw_rate": None,
            "gait": None,
            "gait_windows": [],
        }
        if sel.any():
            row["mean_vx"] = float(np.mean(trial.vx[sel]))
            row["mean_yaw_rate"] = float(np.mean(trial.yaw_rate[sel]))
            if not stop:
                row["ev_pct"] = metrics.finite_or_none(
                    abs(float(np.mean(measured[sel])) - goal[col]) / abs(goal[col]) * 100.0
                )
            row["gait"] = metrics.classify_gait(trial.contacts[sel])
            row["gait_windows"] = metrics.window_gaits(trial.time[sel], trial.contacts[sel])
        rows.append(row)
    return rows


def gait_switches(segments: list[dict]) -> dict[str, int]:
    """Switches between consecutive walking segments' gaits (stops skipped), and inside segments
    (consecutive 1 s windows of one walking segment with different gaits). Only completed
    segments count: the one a fall ends holds the stumble, which is no gait switch."""
    done = [s for s in segments if s["completed"] and not s["stop"]]
    walking = [s["gait"] for s in done if s["gait"] not in (None, "stand")]
    between = sum(a != b for a, b in zip(walking, walking[1:], strict=False))
    inside = 0
    for s in done:
        w = [g for g in s["gait_windows"] if g != "stand"]
        inside += sum(a != b for a, b in zip(w, w[1:], strict=False))
    return {"between_segments": int(between), "inside_segments": int(inside)}


def evaluate_schedules(
    policy,
    schedules: tuple[GoalSchedule, ...],
    trials: int,
    seed: int = 0,
    plots: str = "",
    env=None,
    heading_gain: float = 0.0,
    stand_after: float = 0.0,
) -> list[dict]:
    """Run `trials` randomized trials of each schedule; one result dict per schedule.
    `heading_gain`: the robot's heading hold (sim.heading_hold) at this gain; 0 leaves it off.
    `stand_after`: the robot's stand hold (sim.stand_hold) after this many s of stop goal; 0: off."""
    from sim.env import EnvConfig, Go1Env
    from sim.evaluation.policies import resolve_policy
    from sim.evaluation.rollout import heading_hold_for, rollout, stand_hold_for
    from sim.evaluation.suites import schedule_trial_dynamics, schedule_trial_seed

    env = env or Go1Env(EnvConfig())
    policy = resolve_policy(policy) if isinstance(policy, str) else policy
    hold = heading_hold_for(policy, heading_gain, env.config.control_dt)
    stand = stand_hold_for(policy, stand_after, env)
    results = []
    for si, schedule in enumerate(schedules):
        per_trial = []
        for k in range(trials):
            dyn = schedule_trial_dynamics(seed, si, k)
            trial = rollout(
                env,
                policy,
                schedule,
                dyn,
                seed=schedule_trial_seed(seed, si, k),
                heading_hold=hold,
                stand_hold=stand,
            )
            segments = segment_metrics(trial, schedule)
            per_trial.append(
                {
                    "fell": trial.fell,
                    "duration_s": trial.duration,
                    "segments": segments,
                    "switches": gait_switches(segments),
                }
            )
            if plots:
                plot_schedule_trial(trial, schedule, segments, plots, f"{schedule.name}_{k}")
        results.append(_aggregate(schedule, per_trial))
    return results


def _aggregate(schedule: GoalSchedule, per_trial: list[dict]) -> dict:
    seg_rows = []
    for j, (_, goal) in enumerate(schedule.segments):
        cells = [t["segments"][j] for t in per_trial]
        evs = [c["ev_pct"] for c in cells if c["completed"] and c["ev_pct"] is not None]
        gaits: dict[str, int] = {}
        for c in cells:
            if c["gait"] and c["completed"]:  # a segment cut by a fall: its gait is the stumble
                gaits[c["gait"]] = gaits.get(c["gait"], 0) + 1
        seg_rows.append(
            {
                "goal": list(map(float, goal)),
                "stop": bool(is_stop_goal(goal)),
                "completed": sum(c["completed"] for c in cells),
                "ev_pct_mean": float(np.mean(evs)) if evs else None,
                "mean_speed": _mean([c["mean_vx"] for c in cells if c["completed"]]),
                "gaits": gaits,
            }
        )
    return {
        "name": schedule.name,
        "trials": len(per_trial),
        "stability_pct": metrics.stability_pct([t["fell"] for t in per_trial]),
        "switches_between_mean": _mean([t["switches"]["between_segments"] for t in per_trial]),
        "switches_inside_mean": _mean([t["switches"]["inside_segments"] for t in per_trial]),
        "trials_with_a_switch": sum(t["switches"]["between_segments"] > 0 for t in per_trial),
        "segments": seg_rows,
        "per_trial": per_trial,
    }


def _mean(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def markdown_table(policy: str, results: list[dict], suite: str = "transitions") -> str:
    lines = [
        f"policy `{policy}`, suite `{suite}`",
        "",
        "| schedule | trials | stability % | segment: goal → E_v % / gaits | trials with a gait "
        "switch between segments | switches inside segments (mean) |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        cells = []
        for s in r["segments"]:
            goal = "stop" if s["stop"] else f"{s['goal'][0]:.1f},{s['goal'][1]:+.1f}"
            ev = "" if s["ev_pct_mean"] is None else f"{s['ev_pct_mean']:.0f} "
            gaits = " ".join(f"{g}{n}" for g, n in sorted(s["gaits"].items(), key=lambda x: -x[1]))
            cells.append(f"{goal} → {ev}{gaits}")
        lines.append(
            f"| {r['name']} | {r['trials']} | {r['stability_pct']:.0f} | {'; '.join(cells)} | "
            f"{r['trials_with_a_switch']} | {r['switches_inside_mean'] or 0:.1f} |"
        )
    return "\n".join(lines)


def plot_schedule_trial(
    trial: Trial, schedule: GoalSchedule, segments: list[dict], out_dir: str | Path, name: str
) -> Path:
    """Foot-contact map over the whole schedule, each segment shaded by its gait (paper Fig. 5),
    with commanded and measured forward velocity above it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from protocol.spaces import LEGS

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, (ax_v, ax_c) = plt.subplots(
        2, 1, figsize=(11, 3.8), sharex=True, gridspec_kw={"height_ratios": [1, 1.3]}
    )
    ax_v.plot(trial.time, trial.vx, lw=0.8, label="measured vx")
    ax_v.plot(trial.time, trial.goal[:, 0], "k--", lw=1.0, label="commanded vx")
    ax_v.set_ylabel("vx (m/s)")
    ax_v.legend(loc="upper right", fontsize=8)
    dt = float(np.median(np.diff(trial.time))) if len(trial.time) > 1 else 0.02
    for seg in segments:
        color = GAIT_COLORS.get(seg["gait"] or "", "white")
        ax_c.axvspan(seg["start_s"], seg["end_s"], color=color, alpha=0.25, lw=0)
    for k in range(len(LEGS)):
        on = trial.time[trial.contacts[:, k]]
        ax_c.broken_barh([(t - dt, dt) for t in on], (k - 0.4, 0.8), color="black")
    ax_c.set_yticks(range(4), LEGS)
    ax_c.invert_yaxis()
    ax_c.set_xlabel("time (s)")
    used = sorted({s["gait"] for s in segments if s["gait"]})
    ax_c.legend(
        handles=[Patch(color=GAIT_COLORS.get(g, "white"), alpha=0.4, label=g) for g in used],
        loc="upper right",
        fontsize=8,
        ncol=len(used) or 1,
    )
    ax_v.set_title(f"{name}: foot contacts, segments shaded by gait")
    fig.tight_layout()
    path = out / f"{name}_contacts.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
