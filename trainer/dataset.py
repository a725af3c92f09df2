"""The offline dataset (zarr replay buffer written by sim/) and the delayed-input window sampler.

The store is read through sim.dataset, which owns its layout: s_t (N, 30) measured at tick t,
a_t (N, 12) applied right after measuring s_t, g_t (N, 3), the exclusive cumulative episode ends
(E,), and the typed attrs (`DatasetAttrs`: stand_action a_{-1}, goal ranges, gains, fingerprint).

Window for a target tick t of an episode (docs/architecture.md §4: the request sent right after
measuring s_{t-1} carries tokens up to (s_{t-1}, a_{t-2}) and asks for a_t .. a_{t+n-1}):

- I/O tokens k = t-h .. t-1 pair s_k with a_{k-1}; goals g_k for the same k;
- targets a_t .. a_{t+n-1};
- padding: token k < 0 repeats token 0 = (s_0, stand_action) and g_0; a_{-1} = stand_action;
  targets past the episode end repeat its last action.

Targets start at t = 1: at t = 0 the window would be all padding, identical to the window of t = 1,
with a different target. A target tick that a handover policy acted in (data/expert_id -1, see
sim.collect.HandoverConfig) is no target either; those ticks stay in later windows' histories. All
windows are index arithmetic over arrays held in RAM.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from protocol import go1
from protocol.spaces import is_stop_goal
from sim.dataset import HISTORY_ONLY_ID, DatasetAttrs
from sim.dataset import LocomotionDataset as DatasetStore

logger = logging.getLogger(__name__)


@dataclass
class LocomotionDataset:
    """The whole dataset in RAM plus its metadata."""

    states: np.ndarray  # (N, ds) float32
    actions: np.ndarray  # (N, da) float32
    goals: np.ndarray  # (N, dg) float32
    episode_ends: np.ndarray  # (E,) int64, exclusive cumulative
    stand_action: np.ndarray  # (da,) float32, a_{-1}
    meta: DatasetAttrs = field(default_factory=DatasetAttrs)
    # (N,) int32 index into meta.expert_names: who acted at each row. Never a policy input; only
    # `WindowSampler`'s per-expert start weighting reads it.
    expert_ids: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.states.shape[0]
        if self.actions.shape[0] != n or self.goals.shape[0] != n:
            raise ValueError(
                f"`data/*` arrays must share their length. Got state {self.states.shape}, "
                f"action {self.actions.shape}, goal {self.goals.shape}."
            )
        ends = self.episode_ends
        if ends.ndim != 1 or ends.size == 0 or int(ends[-1]) != n or np.any(np.diff(ends) <= 0):
            raise ValueError(
                f"`meta/episode_ends` must increase strictly and end at {n}. Got {ends[-5:]}."
            )
        if self.stand_action.shape != (self.actions.shape[1],):
            raise ValueError(
                f"`stand_action` must have shape ({self.actions.shape[1]},). "
                f"Got {self.stand_action.shape}."
            )
        if self.expert_ids is not None and self.expert_ids.shape != (n,):
            raise ValueError(f"`expert_ids` must have shape ({n},). Got {self.expert_ids.shape}.")

    @property
    def num_episodes(self) -> int:
        return int(self.episode_ends.shape[0])

    @property
    def episode_starts(self) -> np.ndarray:
        return np.concatenate([[0], self.episode_ends[:-1]]).astype(np.int64)

    @property
    def attrs(self) -> dict[str, Any]:
        """`meta` as the store's plain dict."""
        return self.meta.to_attrs()

    @property
    def fingerprint(self) -> str:
        if self.meta.fingerprint:
            return str(self.meta.fingerprint)
        h = hashlib.sha256()
        for arr in (self.episode_ends, self.states[:: max(1, len(self.states) // 1000)]):
            h.update(np.ascontiguousarray(arr).tobytes())
        return "sha256:" + h.hexdigest()[:16]

    def info(self) -> dict[str, Any]:
        """Metadata the run dir and the checkpoint carry."""
        return {
            "fingerprint": self.fingerprint,
            "goal_ranges": self.meta.goal_ranges,
            "default_goal": self.meta.default_goal,
            "pd_gains": self.meta.pd_gains,
            "stand_action": self.meta.stand_action or self.stand_action.tolist(),
            "expert_names": self.meta.expert_names,
            "num_samples": int(self.states.shape[0]),
            "num_episodes": self.num_episodes,
        }


def load_zarr(path: str | Path, experts: tuple[str, ...] | None = None) -> LocomotionDataset:
    """Read a replay-buffer zarr fully into RAM, optionally only the episodes of `experts`."""
    store = DatasetStore(path)
    meta = store.meta
    states = store.array("state").astype(np.float32, copy=False)
    actions = store.array("action").astype(np.float32, copy=False)
    goals = store.array("goal").astype(np.float32, copy=False)
    expert_ids = store.array("expert_id").astype(np.int32, copy=False)
    ends = store.episode_ends
    if meta.stand_action is not None:
        stand = np.asarray(meta.stand_action, dtype=np.float32)
    else:
        logger.warning("%s has no `stand_action` attribute; using the first action", path)
        stand = actions[0].copy()
    if experts is not None:
        if meta.switch_at_stops:
            raise ValueError(
                f"{path} changes experts inside episodes (after stops), so its episodes cannot be "
                "split by expert: collect the subset with `diffuseloco collect --experts` instead."
            )
        names = list(meta.expert_names or [])
        unknown = sorted(set(experts) - set(names))
        if unknown:
            raise ValueError(f"`experts` {unknown} are not in {path} (it holds {names}).")
        wanted = [names.index(e) for e in experts]
        keep = np.isin(store.episode_expert(), wanted)
        if not keep.any():
            raise ValueError(f"{path} holds no episode of experts {list(experts)}.")
        starts = np.concatenate([[0], ends[:-1]])
        rows = np.concatenate(
            [np.arange(s, e) for s, e in zip(starts[keep], ends[keep], strict=True)]
        )
        states, actions, goals = states[rows], actions[rows], goals[rows]
        expert_ids = expert_ids[rows]
        ends = np.cumsum(ends[keep] - starts[keep]).astype(np.int64)
        per_expert = meta.expert_goal_ranges or {}
        goal_ranges = meta.goal_ranges
        if all(e in per_expert for e in experts):
            # The goal ranges the checkpoint will enforce: the union over the chosen experts only.
            goal_ranges = {
                field_name: [
                    min(per_expert[e][field_name][0] for e in experts),
                    max(per_expert[e][field_name][1] for e in experts),
                ]
                for field_name in per_expert[experts[0]]
            }
        meta = dataclasses.replace(
            meta,
            goal_ranges=goal_ranges,
            expert_names_selected=list(experts),
            # The subset is a different dataset: its fingerprint says so.
            fingerprint=f"{meta.fingerprint or ''}:{'+'.join(experts)}",
        )
    if meta.goal_ranges is not None:
        default = meta.default_goal or go1.DEFAULT_GOAL
        meta = dataclasses.replace(meta, goal_ranges=with_default_goal(meta.goal_ranges, default))
    return LocomotionDataset(
        states=states,
        actions=actions,
        goals=goals,
        episode_ends=ends,
        stand_action=stand,
        meta=meta,
        expert_ids=expert_ids,
    )


def with_default_goal(
    goal_ranges: dict[str, Any], default_goal: dict[str, float]
) -> dict[str, list[float]]:
    """The goal ranges a checkpoint enforces, widened to hold the default goal (the stand).

    Every episode starts and stops at the stand whatever its experts' own ranges (pace's and
    bound's start above 0 m/s), and the checkpoint metadata refuses a default goal outside its
    ranges: without this a pace-only run would train for hours and then fail to export."""
    out = {}
    for name, (lo, hi) in goal_ranges.items():
        stand = default_goal.get(name)
        out[name] = [lo, hi] if stand is None else [min(lo, stand), max(hi, stand)]
    return out


def split_episodes(
    num_episodes: int, val_fraction: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Seeded split of episode ids into (train, val); val is empty for a single episode."""
    order = np.random.default_rng(seed).permutation(num_episodes)
    n_val = 0
    if val_fraction > 0 and num_episodes > 1:
        n_val = min(max(int(round(num_episodes * val_fraction)), 1), num_episodes - 1)
    return np.sort(order[n_val:]), np.sort(order[:n_val])


def ticks_since_restart(goals: np.ndarray, episode_starts: np.ndarray) -> np.ndarray:
    """(N,) for each row, its tick minus the latest earlier (re)start of its episode.

    A restart is an episode's tick 0 or the first tick of a moving goal after a stop goal
    (vx = yaw_rate = 0): the tick at which a standing robot is asked to walk. The window whose
    target is one tick later is then the first one whose history holds that goal; at an episode
    start that is t = 1. Row 0 of an episode has no earlier restart and gets a large value.
    """
    n = goals.shape[0]
    stop = is_stop_goal(goals)
    restart = np.zeros(n, dtype=bool)
    restart[1:] = stop[:-1] & ~stop[1:]
    restart[np.asarray(episode_starts, dtype=np.int64)] = True
    idx = np.where(restart, np.arange(n), 0)
    last = np.maximum.accumulate(idx)  # latest restart at or before each row
    since = np.full(n, np.iinfo(np.int64).max // 2, dtype=np.int64)
    since[1:] = np.arange(1, n) - last[:-1]
    since[np.asarray(episode_starts, dtype=np.int64)] = np.iinfo(np.int64).max // 2
    return since


def _expert_repeats(data: LocomotionDataset, by_name: dict[str, int] | None) -> dict[int, int]:
    """{expert name: copies} as {index into data.expert_ids: copies}, checked against the data."""
    if not by_name:
        return {}
    names = list(data.meta.expert_names or [])
    unknown = sorted(set(by_name) - set(names))
    if data.expert_ids is None or unknown:
        raise ValueError(
            f"`start_expert_repeats` names experts {sorted(by_name)}; the data holds {names}"
            + (f" (not {unknown})." if unknown else " but no per-row expert ids.")
        )
    return {names.index(name): int(copies) for name, copies in by_name.items()}


class WindowSampler:
    """Delayed-input windows over a set of episodes; batches are gathered in numpy, no workers."""

    def __init__(
        self,
        data: LocomotionDataset,
        episodes: np.ndarray,
        history: int,
        horizon: int,
        start_ticks: int = 0,
        start_repeats: int = 0,
        start_expert_repeats: dict[str, int] | None = None,
    ) -> None:
        """`start_repeats` extra copies of every window with t <= `start_ticks` (see TrainConfig);
        `start_expert_repeats` {expert: copies} replaces that count for the early windows whose
        target row that expert acted in."""
        self.history, self.horizon = history, horizon
        starts, ends = data.episode_starts[episodes], data.episode_ends[episodes]
        lengths = ends - starts
        # One sample per target tick t = 1 .. L-1 of each selected episode.
        counts = np.maximum(lengths - 1, 0)
        self._start = np.repeat(starts, counts)  # (M,) global index of the episode's tick 0
        self._length = np.repeat(lengths, counts)  # (M,)
        offsets = np.cumsum(counts) - counts
        self._t = np.arange(int(counts.sum())) - np.repeat(offsets, counts) + 1  # (M,) local t
        if data.expert_ids is not None:  # HISTORY_ONLY_ID rows: history, never targets
            expert_acted = data.expert_ids[self._start + self._t] != HISTORY_ONLY_ID
            self._start, self._length = self._start[expert_acted], self._length[expert_acted]
            self._t = self._t[expert_acted]
        if start_ticks > 0:
            since = ticks_since_restart(data.goals, data.episode_starts)
            early = np.flatnonzero(since[self._start + self._t] <= start_ticks)
            repeats = np.full(early.shape, start_repeats, dtype=np.int64)
            for expert_id, copies in _expert_repeats(data, start_expert_repeats).items():
                repeats[data.expert_ids[self._start[early] + self._t[early]] == expert_id] = copies
            extra = np.repeat(early, repeats)
            self._start = np.concatenate([self._start, self._start[extra]])
            self._length = np.concatenate([self._length, self._length[extra]])
            self._t = np.concatenate([self._t, self._t[extra]])
        self._states = data.states
        self._goals = data.goals
        # Row N holds a_{-1} = stand_action, so padded previous actions are one gather.
        self._actions_padded = np.concatenate([data.actions, data.stand_action[None]], axis=0)
        self._stand_row = data.actions.shape[0]

    def __len__(self) -> int:
        return int(self._t.shape[0])

    def indices(self, sample_ids: np.ndarray) -> dict[str, np.ndarray]:
        """Global row indices of each window: state/goal (B,h), prev_action (B,h), action (B,n)."""
        start = self._start[sample_ids][:, None]
        length = self._length[sample_ids][:, None]
        t = self._t[sample_ids][:, None]
        k = t + np.arange(-self.history, 0)[None, :]  # (B, h) local tick of each I/O token
        k_tok = np.maximum(k, 0)  # k < 0 repeats token 0
        prev = k_tok - 1  # a_{k-1}; -1 means a_{-1} = stand_action
        prev_rows = np.where(prev < 0, self._stand_row, start + prev)
        target = np.minimum(t + np.arange(self.horizon)[None, :], length - 1)  # (B, n)
        return {
            "state": start + k_tok,
            "prev_action": prev_rows,
            "goal": start + k_tok,
            "action": start + target,
        }

    def batch(self, sample_ids: np.ndarray, device: torch.device | str = "cpu") -> dict:
        """Raw-unit batch {state (B,h,ds), prev_action (B,h,da), goal (B,h,dg), action (B,n,da)}."""
        idx = self.indices(np.asarray(sample_ids))
        arrays = {
            "state": self._states[idx["state"]],
            "prev_action": self._actions_padded[idx["prev_action"]],
            "goal": self._goals[idx["goal"]],
            "action": self._actions_padded[idx["action"]],
        }
        return {k: torch.from_numpy(v).to(device, non_blocking=True) for k, v in arrays.items()}

    def epoch_order(self, seed: int, epoch: int, rank: int = 0, world: int = 1) -> np.ndarray:
        """Seeded permutation of sample ids for one epoch, sharded round-robin across ranks."""
        perm = np.random.default_rng([seed, epoch]).permutation(len(self))
        return perm[rank::world]
