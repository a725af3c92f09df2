"""Dataset collection (paper Algorithm 1): experts on randomized dynamics, recorded at 50 Hz.

    diffuseloco collect --out data/go1_1m.zarr --transitions 1000000 --workers 2 --seed 0

The work is split into shards of `shard_size` transitions; shard k is generated from
SeedSequence((seed, k)) by whichever worker picks it up, so the result depends only on the seed
and the shard size (and so is deterministic for a seed and worker count). Finished shards are kept
in `<out>.shards/` and skipped when the command is rerun after an interruption; the parent merges
them into the zarr store and writes `summary.json` beside it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import multiprocessing as mp
import os
import queue as queue_lib
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from protocol import go1
from protocol.spaces import CONTROL_DT
from sim import constants as consts
from sim.dataset import DATA_KEYS, DatasetAttrs, write_dataset
from sim.randomization import Dynamics, DynamicsRanges, sample_dynamics

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CollectConfig:
    """What to collect. Times in seconds."""

    out: str
    transitions: int
    workers: int = 2
    seed: int = 0
    experts: tuple[str, ...] = ("trot", "pace", "bound", "pronk")
    shard_size: int = 25_000
    episode_time: tuple[float, float] = (10.0, 20.0)
    goal_interval: tuple[float, float] = (2.0, 5.0)
    zero_yaw_probability: float = 0.4  # share of goals with yaw_rate 0 (straight walking)
    default_height_probability: float = 0.5  # share of goals at the default height
    fall_margin: float = 0.5  # s of data dropped before a fall
    min_episode_time: float = 1.0  # s; shorter (truncated) episodes are dropped
    # Stops: a goal segment is a stop (vx = yaw_rate = 0) with this probability (never the first
    # one); the expert comes to a stand. When it stood, the next segment's expert is drawn anew
    # from `experts` (the same one or another): after a stop the data holds every gait resuming
    # from the same stand, as at an episode start, so the next gait is not implied by the last.
    stop_probability: float = 0.2
    stop_time: tuple[float, float] = (1.0, 3.0)
    switch_at_stops: bool = True
    ranges: DynamicsRanges = field(default_factory=DynamicsRanges)

    def __post_init__(self) -> None:
        from sim.experts import EXPERTS

        if self.transitions < 1:
            raise ValueError(f"`transitions` must be >= 1. Got {self.transitions}.")
        if self.workers < 1:
            raise ValueError(f"`workers` must be >= 1. Got {self.workers}.")
        if self.shard_size < 100:
            raise ValueError(f"`shard_size` must be >= 100. Got {self.shard_size}.")
        unknown = [e for e in self.experts if e not in EXPERTS]
        if not self.experts or unknown:
            raise ValueError(
                f"`experts` must name registered experts {sorted(EXPERTS)}. Got {self.experts}."
            )
        if not 0.0 <= self.stop_probability < 1.0:
            raise ValueError(f"`stop_probability` must lie in [0, 1). Got {self.stop_probability}.")
        for name in ("episode_time", "goal_interval", "stop_time"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"`{name}` must be (lo, hi) with 0 < lo <= hi. Got {(lo, hi)}.")

    def fingerprint(self) -> str:
        """Hash of everything that determines the data: this config (less `out` and `workers`),
        the seed, the experts' gait parameters, goal ranges and feedback gains."""
        from sim.experts import GAITS, GOAL_RANGES, FeedbackGains

        blob = dataclasses.asdict(self)
        blob.pop("out")
        blob.pop("workers")
        if not self.ranges.action_noise_probability:
            # Datasets collected before action noise existed keep their fingerprint.
            for key in ("action_noise_probability", "action_noise_std"):
                blob["ranges"].pop(key)
        blob["gaits"] = {n: dataclasses.asdict(GAITS[n]) for n in self.experts}
        blob["goal_ranges"] = {n: GOAL_RANGES[n].as_dict() for n in self.experts}
        blob["feedback_gains"] = dataclasses.asdict(FeedbackGains())
        blob["pd_gains"] = [consts.KP_NOMINAL, consts.KD_NOMINAL]
        return hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]

    def shard_counts(self) -> list[int]:
        n_full, rest = divmod(self.transitions, self.shard_size)
        return [self.shard_size] * n_full + ([rest] if rest else [])


def _sample_goal(rng: np.random.Generator, cfg: CollectConfig, goal_range) -> np.ndarray:
    vx = rng.uniform(*goal_range.vx)
    yaw = 0.0 if rng.random() < cfg.zero_yaw_probability else rng.uniform(*goal_range.yaw_rate)
    lo, hi = goal_range.height
    height = (
        go1.DEFAULT_GOAL["height"]
        if rng.random() < cfg.default_height_probability
        else rng.uniform(lo, hi)
    )
    return np.array([vx, yaw, float(np.clip(height, lo, hi))])


def run_episode(
    env, experts: list, expert_id: int, rng: np.random.Generator, cfg: CollectConfig, max_ticks: int
):
    """Roll out one episode starting with `experts[expert_id]`; returns (arrays, fell, dynamics)
    with the pre-fall margin already dropped. `arrays["expert_id"]` says who acted at each tick."""
    dynamics = sample_dynamics(rng, cfg.ranges)
    obs = env.reset(seed=int(rng.integers(2**31)), dynamics=dynamics)
    expert = experts[expert_id]
    expert.reset(env.truth())
    n_ticks = min(max_ticks, round(rng.uniform(*cfg.episode_time) / CONTROL_DT))
    rec = {key: [] for key in DATA_KEYS}
    goal = _sample_goal(rng, cfg, expert.goal_range)
    next_goal = round(rng.uniform(*cfg.goal_interval) / CONTROL_DT)
    stopped = False
    fell = False
    for tick in range(n_ticks):
        if tick == next_goal:
            if stopped and cfg.switch_at_stops and getattr(expert, "standing", False):
                expert_id = int(rng.integers(len(experts)))
                expert = experts[expert_id]
                expert.reset(env.truth())
            stopped = not stopped and rng.random() < cfg.stop_probability
            if stopped:
                goal = np.array([0.0, 0.0, go1.DEFAULT_GOAL["height"]])
                next_goal += round(rng.uniform(*cfg.stop_time) / CONTROL_DT)
            else:
                goal = _sample_goal(rng, cfg, expert.goal_range)
                next_goal += round(rng.uniform(*cfg.goal_interval) / CONTROL_DT)
        truth = env.truth()
        action = expert.act(truth, goal)
        rec["state"].append(obs.state)
        rec["action"].append(action)
        rec["goal"].append(goal)
        rec["expert_id"].append(expert_id)
        rec["foot_contacts"].append(obs.foot_contacts)
        rec["base_lin_vel"].append(obs.base_lin_vel_body)
        rec["base_ang_vel_true"].append(obs.base_ang_vel_body)
        obs = env.step(action)
        if obs.fallen:
            fell = True
            break
    arrays = {k: np.asarray(v, dtype=DATA_KEYS[k][1]) for k, v in rec.items()}
    if fell:
        keep = max(0, len(arrays["state"]) - round(cfg.fall_margin / CONTROL_DT))
        arrays = {k: v[:keep] for k, v in arrays.items()}
    return arrays, fell, dynamics


def generate_shard(cfg: CollectConfig, index: int, count: int, progress=None) -> dict:
    """Collect `count` transitions for shard `index`; returns episodes and per-expert statistics."""
    from sim.env import EnvConfig, Go1Env
    from sim.experts import EXPERTS

    rng = np.random.default_rng(np.random.SeedSequence((cfg.seed, index)))
    env = Go1Env(EnvConfig())
    experts = [EXPERTS[name]() for name in cfg.experts]
    min_len = round(cfg.min_episode_time / CONTROL_DT)
    episodes, stats = [], {n: {"episodes": 0, "falls": 0, "transitions": 0} for n in cfg.experts}
    dropped, done, reported = 0, 0, 0
    while done < count:
        eid = int(rng.integers(len(experts)))
        arrays, fell, dynamics = run_episode(env, experts, eid, rng, cfg, count - done)
        if fell and len(arrays["expert_id"]):
            stats[cfg.experts[int(arrays["expert_id"][-1])]]["falls"] += 1
        n = len(arrays["state"])
        if n < min_len and n < count - done:
            dropped += n
            continue
        episodes.append((arrays, eid, dynamics.to_array()))
        stats[cfg.experts[eid]]["episodes"] += 1
        ids, counts = np.unique(arrays["expert_id"], return_counts=True)
        for i, k in zip(ids, counts, strict=True):
            stats[cfg.experts[int(i)]]["transitions"] += int(k)
        done += n
        if progress is not None:
            progress.put(done - reported)
            reported = done
    return {"episodes": episodes, "stats": stats, "dropped": dropped}


def _shard_path(cfg: CollectConfig, index: int) -> Path:
    return Path(f"{cfg.out}.shards") / f"shard_{index:05d}.npz"


def _worker(args) -> int:
    cfg, index, count, queue = args
    result = generate_shard(cfg, index, count, progress=queue)
    path = _shard_path(cfg, index)
    flat: dict[str, np.ndarray] = {}
    for key in DATA_KEYS:
        flat[f"data_{key}"] = np.concatenate([ep[0][key] for ep in result["episodes"]])
    flat["lengths"] = np.array([len(ep[0]["state"]) for ep in result["episodes"]], dtype=np.int64)
    flat["experts"] = np.array([ep[1] for ep in result["episodes"]], dtype=np.int32)
    flat["dynamics"] = np.stack([ep[2] for ep in result["episodes"]])
    flat["stats"] = np.array(json.dumps({"stats": result["stats"], "dropped": result["dropped"]}))
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **flat)
    os.replace(tmp, path)
    return index


def collect(cfg: CollectConfig, show_progress: bool = True) -> dict:
    """Run the whole collection (resuming finished shards), merge, and write the summary."""
    from tqdm import tqdm

    from sim.experts import GOAL_RANGES

    counts = cfg.shard_counts()
    Path(f"{cfg.out}.shards").mkdir(parents=True, exist_ok=True)
    pending = [i for i in range(len(counts)) if not _shard_path(cfg, i).exists()]
    resumed = sum(counts[i] for i in range(len(counts)) if i not in pending)
    start = time.perf_counter()
    bar = tqdm(
        total=cfg.transitions, initial=resumed, unit="tr", disable=not show_progress, smoothing=0.1
    )
    if pending:
        ctx = mp.get_context("spawn")
        queue = ctx.Manager().Queue()
        jobs = [(cfg, i, counts[i], queue) for i in pending]
        with ctx.Pool(min(cfg.workers, len(pending))) as pool:
            result = pool.map_async(_worker, jobs, chunksize=1)
            while not result.ready() or not queue.empty():
                try:
                    bar.update(queue.get(timeout=0.5))
                except queue_lib.Empty:
                    continue
            result.get()  # re-raises a worker's error
    bar.close()
    elapsed = time.perf_counter() - start
    summary = _merge(cfg, counts, GOAL_RANGES)
    generated = cfg.transitions - resumed
    summary["throughput_transitions_per_s"] = round(generated / elapsed, 1) if generated else None
    summary["elapsed_s"] = round(elapsed, 1)
    summary["resumed_transitions"] = resumed
    Path(cfg.out).parent.mkdir(parents=True, exist_ok=True)
    (Path(cfg.out).parent / "summary.json").write_text(json.dumps(summary, indent=2))
    (Path(f"{cfg.out}.summary.json")).write_text(json.dumps(summary, indent=2))
    return summary


def _merge(cfg: CollectConfig, counts: list[int], goal_ranges) -> dict:
    data: dict[str, list[np.ndarray]] = {k: [] for k in DATA_KEYS}
    lengths, experts, dynamics = [], [], []
    stats = {n: {"episodes": 0, "falls": 0, "transitions": 0} for n in cfg.experts}
    dropped = 0
    for i in range(len(counts)):
        with np.load(_shard_path(cfg, i)) as shard:
            for key in DATA_KEYS:
                data[key].append(shard[f"data_{key}"])
            lengths.extend(shard["lengths"].tolist())
            experts.extend(shard["experts"].tolist())
            dynamics.append(shard["dynamics"])
            extra = json.loads(str(shard["stats"]))
        dropped += extra["dropped"]
        for name, s in extra["stats"].items():
            for k, v in s.items():
                stats[name][k] += v
    union = None
    for name in cfg.experts:
        union = goal_ranges[name] if union is None else union.union(goal_ranges[name])
    attrs = DatasetAttrs.go1(
        cfg.experts,
        union.as_dict(),
        expert_goal_ranges={n: goal_ranges[n].as_dict() for n in cfg.experts},
        fingerprint=cfg.fingerprint(),
        switch_at_stops=bool(cfg.switch_at_stops and cfg.stop_probability > 0),
        seed=cfg.seed,
    )
    write_dataset(
        cfg.out, data, lengths, experts, np.concatenate(dynamics), Dynamics.field_names(), attrs
    )
    return {
        "out": cfg.out,
        "transitions": int(sum(lengths)),
        "episodes": len(lengths),
        "per_expert": stats,
        "falls": sum(s["falls"] for s in stats.values()),
        "fall_policy": (
            f"an episode ends at a fall; the last {cfg.fall_margin} s before it are dropped; "
            f"episodes shorter than {cfg.min_episode_time} s are dropped"
        ),
        "dropped_transitions": dropped,
        "truncation_policy": "the last episode of each shard is cut to fill the shard exactly",
        "fingerprint": cfg.fingerprint(),
    }
