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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from protocol import go1
from protocol.spaces import CONTROL_DT
from sim import constants as consts
from sim.dataset import DATA_KEYS, HISTORY_ONLY_ID, DatasetAttrs, write_dataset
from sim.randomization import Dynamics, DynamicsRanges, sample_dynamics
from sim.receding_horizon import RecedingHorizon

if TYPE_CHECKING:
    from sim.env import TrueState
    from sim.experts.base import Expert

logger = logging.getLogger(__name__)

# How a handed-over episode's expert takes over, newest first. "at_speed_in_stride":
# `Expert.take_over`, at the robot's speed with the gait clock set to the stride the feet are in.
# "at_speed": at its speed, the clock restarted at the gait's start phase (go1_walk_takeover,
# 061911df66270151). "reset": a start from the stand, which braked a walking robot almost to a stop
# (go1_walk_handover, ee51dc36b7100f9d, collected before the takeover was named: its fingerprint
# lacks the key). The older ones stay so that those datasets can be made again.
TAKEOVERS = ("at_speed_in_stride", "at_speed", "reset")


def hand_over(expert: Expert, truth: TrueState, takeover: str = TAKEOVERS[0]) -> None:
    """Give `expert` the robot `truth` describes, the way `takeover` (one of TAKEOVERS) names."""
    if takeover not in TAKEOVERS:
        raise ValueError(f"`takeover` must be one of {TAKEOVERS}. Got {takeover!r}.")
    if takeover == "reset":
        expert.reset(truth)
    else:
        expert.take_over(truth, in_stride=takeover == "at_speed_in_stride")


MAX_DROPPED_IN_A_ROW = 200  # episodes: past this a shard would never fill, so it stops


@dataclass(frozen=True)
class HandoverConfig:
    """Episodes whose first ticks a learned policy drives before the episode's expert takes over
    from wherever it left the robot, at its speed (`Expert.take_over`; DAgger-style start data).
    The experts start from a settled stand; a diffusion policy's first steps may blend gaits, a state no expert start shows, so the
    data then holds each gait recovering from the policy's own first steps. The policy's ticks are
    history only: never a training target (`trainer.dataset.WindowSampler`)."""

    policy: str  # a --policy spec, e.g. checkpoint:checkpoints/go1_walk.onnx
    checkpoint_id: str  # what `policy` resolved to when the collection was set up
    probability: float = 0.5  # share of episodes that start under the policy
    ticks: tuple[int, int] = (5, 50)  # lo, hi: 50 Hz ticks the policy drives, uniform
    takeover: str = TAKEOVERS[0]  # how the expert takes over: one of TAKEOVERS

    def __post_init__(self) -> None:
        if not 0.0 < self.probability <= 1.0:
            raise ValueError(f"`handover.probability` must lie in (0, 1]. Got {self.probability}.")
        lo, hi = self.ticks
        if not 1 <= lo <= hi:
            raise ValueError(
                f"`handover.ticks` must be (lo, hi) with 1 <= lo <= hi. Got {self.ticks}."
            )
        if not self.checkpoint_id:
            raise ValueError("`handover.checkpoint_id` must name the policy's weights.")
        if self.takeover not in TAKEOVERS:
            raise ValueError(
                f"`handover.takeover` must be one of {TAKEOVERS}. Got {self.takeover!r}."
            )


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
    # A share of the episodes that begin with a stop: the expert stands from the start for a
    # `stop_time` draw, then walks off in a gait drawn anew (such an episode is never handed
    # over). 0 (the default) draws no random number for it, so earlier datasets come out the same.
    first_stop_probability: float = 0.0
    switch_at_stops: bool = True
    ranges: DynamicsRanges = field(default_factory=DynamicsRanges)
    handover: HandoverConfig | None = None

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
        if not 0.0 <= self.first_stop_probability <= 1.0:
            raise ValueError(
                f"`first_stop_probability` must lie in [0, 1]. Got {self.first_stop_probability}."
            )
        for name in ("episode_time", "goal_interval", "stop_time"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"`{name}` must be (lo, hi) with 0 < lo <= hi. Got {(lo, hi)}.")
        if (
            self.handover is not None
            and self.handover.ticks[1] * CONTROL_DT >= self.goal_interval[0]
        ):
            # The first goal must still hold when the expert takes over.
            raise ValueError(
                f"`handover.ticks` {self.handover.ticks} must end before the first goal change "
                f"(`goal_interval` starts at {self.goal_interval[0]} s)."
            )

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
        if self.handover is None:  # and those collected before handover starts existed, theirs
            blob.pop("handover")
        elif self.handover.takeover == "reset":  # and those before the takeover was named, theirs
            blob["handover"].pop("takeover")
        if not self.first_stop_probability:  # and before episodes could begin standing, theirs
            blob.pop("first_stop_probability")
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
    env,
    experts: list,
    expert_id: int,
    rng: np.random.Generator,
    cfg: CollectConfig,
    max_ticks: int,
    handover_policy=None,
):
    """Roll out one episode starting with `experts[expert_id]`; returns (arrays, fell_under,
    dynamics) with the pre-fall margin already dropped. `arrays["expert_id"]` says who acted at each
    tick (`HISTORY_ONLY_ID` for `handover_policy`, which drives the first ticks of a share of the
    episodes when `cfg.handover` is set; an episode left with no expert tick is emptied);
    `fell_under` is who acted when the robot fell, None if it did not."""
    dynamics = sample_dynamics(rng, cfg.ranges)
    obs = env.reset(seed=int(rng.integers(2**31)), dynamics=dynamics)
    expert = experts[expert_id]
    expert.reset(env.truth())
    n_ticks = min(max_ticks, round(rng.uniform(*cfg.episode_time) / CONTROL_DT))
    rec = {key: [] for key in DATA_KEYS}
    stop_goal = np.array([0.0, 0.0, go1.DEFAULT_GOAL["height"]])
    stopped = bool(cfg.first_stop_probability) and rng.random() < cfg.first_stop_probability
    if stopped:  # stand from the start; the next segment walks (a stop never follows a stop)
        goal = stop_goal.copy()
        next_goal = round(rng.uniform(*cfg.stop_time) / CONTROL_DT)
    else:
        goal = _sample_goal(rng, cfg, expert.goal_range)
        next_goal = round(rng.uniform(*cfg.goal_interval) / CONTROL_DT)
    policy_ticks, driver = 0, None
    if cfg.handover is not None and not stopped and rng.random() < cfg.handover.probability:
        policy_ticks = int(rng.integers(cfg.handover.ticks[0], cfg.handover.ticks[1] + 1))
        if policy_ticks >= n_ticks:  # a shard's last, cut episode: the expert's ticks come first
            policy_ticks = 0
        else:
            handover_policy.reset()
            driver = RecedingHorizon(handover_policy)
    fell_under = None
    prev_action = None
    for tick in range(n_ticks):
        if tick == next_goal:
            if stopped and cfg.switch_at_stops and getattr(expert, "standing", False):
                expert_id = int(rng.integers(len(experts)))
                expert = experts[expert_id]
                expert.reset(env.truth())
            stopped = not stopped and rng.random() < cfg.stop_probability
            if stopped:
                goal = stop_goal.copy()
                next_goal += round(rng.uniform(*cfg.stop_time) / CONTROL_DT)
            else:
                goal = _sample_goal(rng, cfg, expert.goal_range)
                next_goal += round(rng.uniform(*cfg.goal_interval) / CONTROL_DT)
        if tick < policy_ticks:
            action, acting = driver.act(obs.state, prev_action, goal), HISTORY_ONLY_ID
        else:
            if tick == policy_ticks > 0:  # take over from wherever the policy left the robot
                hand_over(expert, env.truth(), cfg.handover.takeover)
            action, acting = expert.act(env.truth(), goal), expert_id
        rec["state"].append(obs.state)
        rec["action"].append(action)
        rec["goal"].append(goal)
        rec["expert_id"].append(acting)
        rec["foot_contacts"].append(obs.foot_contacts)
        rec["base_lin_vel"].append(obs.base_lin_vel_body)
        rec["base_ang_vel_true"].append(obs.base_ang_vel_body)
        obs = env.step(action)
        prev_action = action
        if obs.fallen:
            fell_under = acting
            break
    arrays = {k: np.asarray(v, dtype=DATA_KEYS[k][1]) for k, v in rec.items()}
    if fell_under is not None:
        keep = max(0, len(arrays["state"]) - round(cfg.fall_margin / CONTROL_DT))
        arrays = {k: v[:keep] for k, v in arrays.items()}
    if policy_ticks and not (arrays["expert_id"] != HISTORY_ONLY_ID).any():
        arrays = {k: v[:0] for k, v in arrays.items()}  # nothing in it to learn from
    return arrays, fell_under, dynamics


def generate_shard(
    cfg: CollectConfig,
    index: int,
    count: int,
    progress=None,
    policy_factory: Callable[[], object] | None = None,
) -> dict:
    """Collect `count` transitions for shard `index`; returns episodes and per-expert statistics.
    `policy_factory` builds `cfg.handover`'s policy, afresh for each shard, so that its sampling
    noise, like everything else in a shard, depends on the shard alone."""
    from sim.env import EnvConfig, Go1Env
    from sim.experts import EXPERTS

    rng = np.random.default_rng(np.random.SeedSequence((cfg.seed, index)))
    env = Go1Env(EnvConfig())
    experts = [EXPERTS[name]() for name in cfg.experts]
    handover_policy = _handover_policy(cfg, policy_factory)
    min_len = round(cfg.min_episode_time / CONTROL_DT)
    episodes, stats = [], {n: {"episodes": 0, "falls": 0, "transitions": 0} for n in cfg.experts}
    handover = {"episodes": 0, "falls": 0, "transitions": 0}  # the policy's ticks
    dropped, done, reported, in_a_row = 0, 0, 0, 0
    while done < count:
        eid = int(rng.integers(len(experts)))
        arrays, fell_under, dynamics = run_episode(
            env, experts, eid, rng, cfg, count - done, handover_policy
        )
        if fell_under is not None:
            who = handover if fell_under == HISTORY_ONLY_ID else stats[cfg.experts[fell_under]]
            who["falls"] += 1
        n = len(arrays["state"])
        if n < min_len and n < count - done:
            dropped += n
            in_a_row += 1
            if in_a_row >= MAX_DROPPED_IN_A_ROW:
                raise RuntimeError(
                    f"shard {index}: {in_a_row} episodes in a row fell or ended within "
                    f"{cfg.min_episode_time} s; check the experts, the ranges or `handover.policy`."
                )
            continue
        in_a_row = 0
        episodes.append((arrays, eid, dynamics.to_array()))
        stats[cfg.experts[eid]]["episodes"] += 1
        ids, counts = np.unique(arrays["expert_id"], return_counts=True)
        for i, k in zip(ids, counts, strict=True):
            who = handover if i == HISTORY_ONLY_ID else stats[cfg.experts[int(i)]]
            who["transitions"] += int(k)
        handover["episodes"] += bool((ids == HISTORY_ONLY_ID).any())
        done += n
        if progress is not None:
            progress.put(done - reported)
            reported = done
    return {"episodes": episodes, "stats": stats, "dropped": dropped, "handover": handover}


def _handover_policy(cfg: CollectConfig, policy_factory: Callable[[], object] | None):
    """`cfg.handover`'s policy, checked to be the weights the collection was set up with."""
    if cfg.handover is None:
        return None
    if policy_factory is None:
        raise ValueError("`handover` needs a policy_factory that builds its policy.")
    policy = policy_factory()
    found = getattr(policy, "checkpoint_id", None)
    if found != cfg.handover.checkpoint_id:
        raise ValueError(
            f"`handover.policy` {cfg.handover.policy!r} is now {found}, not the "
            f"{cfg.handover.checkpoint_id} this collection began with."
        )
    return policy


def _shard_path(cfg: CollectConfig, index: int) -> Path:
    return Path(f"{cfg.out}.shards") / f"shard_{index:05d}.npz"


class ShardsMismatch(ValueError):
    """A shards folder left by a collection with another fingerprint."""


def check_shards_belong(cfg: CollectConfig) -> None:
    """Make `<out>.shards` and stamp it with the collection's fingerprint, or refuse to resume into
    one another collection left: its shards would be merged under this fingerprint."""
    folder = Path(f"{cfg.out}.shards")
    folder.mkdir(parents=True, exist_ok=True)
    stamp, fingerprint = folder / "fingerprint", cfg.fingerprint()
    if stamp.is_file():
        found = stamp.read_text().strip()
        if found != fingerprint:
            raise ShardsMismatch(
                f"{folder} holds shards of another collection (fingerprint {found}, this one "
                f"{fingerprint}): repeat that command to resume it, or delete the folder."
            )
        return
    if any(folder.glob("shard_*.npz")):
        # Left by a version that did not stamp its shards: they cannot be checked.
        logger.warning("%s has shards but no fingerprint; taking them as this collection's", folder)
    stamp.write_text(fingerprint + "\n")


def _worker(args) -> int:
    cfg, index, count, queue, policy_factory = args
    result = generate_shard(cfg, index, count, progress=queue, policy_factory=policy_factory)
    path = _shard_path(cfg, index)
    flat: dict[str, np.ndarray] = {}
    for key in DATA_KEYS:
        flat[f"data_{key}"] = np.concatenate([ep[0][key] for ep in result["episodes"]])
    flat["lengths"] = np.array([len(ep[0]["state"]) for ep in result["episodes"]], dtype=np.int64)
    flat["experts"] = np.array([ep[1] for ep in result["episodes"]], dtype=np.int32)
    flat["dynamics"] = np.stack([ep[2] for ep in result["episodes"]])
    flat["stats"] = np.array(
        json.dumps(
            {"stats": result["stats"], "dropped": result["dropped"], "handover": result["handover"]}
        )
    )
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **flat)
    os.replace(tmp, path)
    return index


def collect(
    cfg: CollectConfig,
    show_progress: bool = True,
    policy_factory: Callable[[], object] | None = None,
) -> dict:
    """Run the whole collection (resuming finished shards), merge, and write the summary.
    `policy_factory` (for `cfg.handover`) must pickle: workers are spawned processes."""
    from tqdm import tqdm

    from sim.experts import GOAL_RANGES

    counts = cfg.shard_counts()
    check_shards_belong(cfg)
    pending = [i for i in range(len(counts)) if not _shard_path(cfg, i).exists()]
    resumed = sum(counts[i] for i in range(len(counts)) if i not in pending)
    start = time.perf_counter()
    bar = tqdm(
        total=cfg.transitions, initial=resumed, unit="tr", disable=not show_progress, smoothing=0.1
    )
    if pending:
        ctx = mp.get_context("spawn")
        queue = ctx.Manager().Queue()
        jobs = [(cfg, i, counts[i], queue, policy_factory) for i in pending]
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
    handover = {"episodes": 0, "falls": 0, "transitions": 0}
    for i in range(len(counts)):
        with np.load(_shard_path(cfg, i)) as shard:
            for key in DATA_KEYS:
                data[key].append(shard[f"data_{key}"])
            lengths.extend(shard["lengths"].tolist())
            experts.extend(shard["experts"].tolist())
            dynamics.append(shard["dynamics"])
            extra = json.loads(str(shard["stats"]))
        dropped += extra["dropped"]
        for k, v in extra.get("handover", {}).items():
            handover[k] += v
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
        handover=None if cfg.handover is None else dataclasses.asdict(cfg.handover),
    )
    write_dataset(
        cfg.out, data, lengths, experts, np.concatenate(dynamics), Dynamics.field_names(), attrs
    )
    summary = {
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
    if cfg.handover is not None:  # the policy's ticks and its falls, apart from the experts'
        summary["handover"] = {**dataclasses.asdict(cfg.handover), **handover}
    return summary
