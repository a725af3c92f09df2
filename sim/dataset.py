"""The offline locomotion dataset: a zarr v3 store laid out like diffusion_policy's replay buffer.

data/state            (N, 30) float32  s_t, measured at tick t (with sensor noise)
data/action           (N, 12) float32  a_t, applied right after measuring s_t (absolute targets)
data/goal             (N, 3)  float32  g_t, the goal active at tick t (vx, yaw_rate, height)
data/expert_id        (N,)    int32    never a policy input; index into attrs["expert_names"], or -1
                                         on rows that are history, never a target: where
                                         attrs["handover"]'s policy acted, or a recording's first
                                         ticks of an episode it joined mid-way; training reads it
                                         to drop those targets and to weight start windows
                                         (--start-expert-repeats)
data/foot_contacts    (N, 4)  uint8    analysis only, FR FL RR RL
data/base_lin_vel     (N, 3)  float32  analysis only, true, base frame
data/base_ang_vel_true (N, 3) float32  analysis only, true, base frame
meta/episode_ends     (E,)    int64    exclusive end index of each episode, cumulative
meta/episode_expert   (E,)    int32
meta/episode_dynamics (E, D)  float32  columns named by its attrs["fields"]

The root attrs are described once, by `DatasetAttrs`; this module is the only code that knows the
layout's keys: collect and the recorder write through `write_dataset`, the trainer, the LeRobot
export and the tests read through `LocomotionDataset`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from protocol import go1
from protocol.spaces import CONTROL_DT, GOAL_FIELDS, STATE_LAYOUT

FORMAT = "diffuseloco-replay-v1"

DATA_KEYS: dict[str, tuple[tuple[int, ...], str]] = {
    "state": ((30,), "float32"),
    "action": ((12,), "float32"),
    "goal": ((3,), "float32"),
    "expert_id": ((), "int32"),
    "foot_contacts": ((4,), "uint8"),
    "base_lin_vel": ((3,), "float32"),
    "base_ang_vel_true": ((3,), "float32"),
}
CHUNK_ROWS = 16384
# data/expert_id of rows that are history, never a target: the ticks a handover policy (not an
# expert) acted in, and a recording's first ticks of an episode it joined after tick 0.
HISTORY_ONLY_ID = -1


@dataclass
class DatasetAttrs:
    """The store's root attrs. None means absent from the store (older or hand-made datasets), and
    `to_attrs` leaves it out again, so a store's attrs read back and written out unchanged; keys this
    class does not name travel in `extra`. Writers start from `DatasetAttrs.go1(...)`."""

    expert_names: list[str] | None = None  # data/expert_id indexes this
    state_layout: list[list] | None = None  # [[name, size], ...] of a state row
    goal_fields: list[str] | None = None
    action_mode: str | None = None  # "absolute": actions are joint targets, not deltas
    stand_action: list[float] | None = None  # a_{-1}, the padding before an episode's first action
    pd_gains: dict[str, float] | None = None  # {"kp", "kd"}
    goal_ranges: dict[str, list[float]] | None = None  # {field: [lo, hi]} over the whole store
    expert_goal_ranges: dict[str, dict[str, list[float]]] | None = None  # per expert name
    default_goal: dict[str, float] | None = None
    fingerprint: str | None = None
    # Experts may change inside an episode (after a stop): meta/episode_expert is the first.
    switch_at_stops: bool | None = None
    seed: int | None = None
    control_dt: float | None = None  # s
    format: str | None = None
    source: str | None = None  # "recorded" for robot recordings
    dynamics_known: bool | None = None  # False: meta/episode_dynamics holds nominal values
    robot_episodes: list[list] | None = None  # [[robot_id, episode, first_tick], ...]
    expert_names_selected: list[str] | None = None  # set by a reader that kept only these experts
    # sim.collect.HandoverConfig as a dict: a policy drove some episodes' first ticks (expert_id -1).
    handover: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def go1(cls, expert_names: Sequence[str], goal_ranges: Mapping, **fields: Any) -> DatasetAttrs:
        """The attrs of a Go1 dataset written today: the robot's facts plus `fields`."""
        return cls(
            expert_names=list(expert_names),
            state_layout=[[name, size] for name, size in STATE_LAYOUT],
            goal_fields=list(GOAL_FIELDS),
            action_mode="absolute",
            stand_action=[float(x) for x in go1.HOME_POSE],
            pd_gains=dict(go1.NOMINAL_PD_GAINS),
            goal_ranges=dict(goal_ranges),
            default_goal=dict(go1.DEFAULT_GOAL),
            control_dt=CONTROL_DT,
            format=FORMAT,
            **fields,
        )

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any]) -> DatasetAttrs:
        # Through JSON so the values are plain lists and dicts whatever the store handed back.
        doc = json.loads(json.dumps(dict(attrs), default=lambda o: np.asarray(o).tolist()))
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        extra = {k: v for k, v in doc.items() if k not in names}
        return cls(**{k: v for k, v in doc.items() if k in names}, extra=extra)

    def to_attrs(self) -> dict[str, Any]:
        doc = {k: v for k, v in dataclasses.asdict(self).items() if v is not None and k != "extra"}
        return {**doc, **self.extra}


def _concat(parts: Sequence[np.ndarray], tail: tuple[int, ...], dtype: str) -> np.ndarray:
    if not parts:
        return np.zeros((0, *tail), dtype=dtype)
    return np.concatenate(parts).astype(dtype, copy=False)


def write_dataset(
    path: str | Path,
    data: Mapping[str, Sequence[np.ndarray]],
    episode_lengths: Sequence[int],
    episode_expert: Sequence[int],
    episode_dynamics: np.ndarray,
    dynamics_fields: Sequence[str],
    attrs: DatasetAttrs,
) -> None:
    """Write a whole dataset (overwriting `path`). `data[key]` is a list of per-episode arrays."""
    root = zarr.open_group(str(path), mode="w", zarr_format=3)
    root.attrs.update(attrs.to_attrs())
    group = root.require_group("data")
    for key, (tail, dtype) in DATA_KEYS.items():
        values = _concat(data.get(key, []), tail, dtype)
        arr = group.create_array(
            key,
            shape=values.shape,
            dtype=dtype,
            chunks=(CHUNK_ROWS, *tail) if tail else (CHUNK_ROWS,),
        )
        if values.size:
            arr[...] = values
    meta = root.require_group("meta")
    ends = np.cumsum(np.asarray(episode_lengths, dtype=np.int64))
    meta.create_array("episode_ends", shape=ends.shape, dtype="int64")[...] = ends
    experts = np.asarray(episode_expert, dtype=np.int32)
    meta.create_array("episode_expert", shape=experts.shape, dtype="int32")[...] = experts
    dyn = np.asarray(episode_dynamics, dtype=np.float32).reshape(len(ends), len(dynamics_fields))
    dyn_arr = meta.create_array("episode_dynamics", shape=dyn.shape, dtype="float32")
    dyn_arr[...] = dyn
    dyn_arr.attrs["fields"] = list(dynamics_fields)


class LocomotionDataset:
    """Read access to a dataset store: `ds.array("state")`, `ds.episode_ends`, `ds.meta` (typed)
    and `ds.attrs` (the same, as the store's plain dict)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.root = zarr.open_group(str(path), mode="r")
        self.meta = DatasetAttrs.from_attrs(self.root.attrs)
        self.attrs: dict[str, Any] = self.meta.to_attrs()
        self.episode_ends = np.asarray(self.root["meta/episode_ends"][...], dtype=np.int64)

    def array(self, key: str) -> np.ndarray:
        """`data/<key>`, one of DATA_KEYS, whole."""
        return np.asarray(self.root[f"data/{key}"][...])

    def episode_expert(self) -> np.ndarray:
        """(E,) the expert that started each episode, an index into `meta.expert_names`."""
        return np.asarray(self.root["meta/episode_expert"][...])

    @property
    def n_transitions(self) -> int:
        return int(self.episode_ends[-1]) if len(self.episode_ends) else 0

    @property
    def n_episodes(self) -> int:
        return len(self.episode_ends)

    def episode_slices(self) -> list[slice]:
        starts = np.concatenate([[0], self.episode_ends[:-1]])
        return [slice(int(s), int(e)) for s, e in zip(starts, self.episode_ends, strict=True)]
