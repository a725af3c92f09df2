"""The offline locomotion dataset: a zarr v3 store laid out like diffusion_policy's replay buffer.

data/state            (N, 30) float32  s_t, measured at tick t (with sensor noise)
data/action           (N, 12) float32  a_t, applied right after measuring s_t (absolute targets)
data/goal             (N, 3)  float32  g_t, the goal active at tick t (vx, yaw_rate, height)
data/expert_id        (N,)    int32    analysis only, index into attrs["expert_names"]
data/foot_contacts    (N, 4)  uint8    analysis only, FR FL RR RL
data/base_lin_vel     (N, 3)  float32  analysis only, true, base frame
data/base_ang_vel_true (N, 3) float32  analysis only, true, base frame
meta/episode_ends     (E,)    int64    exclusive end index of each episode, cumulative
meta/episode_expert   (E,)    int32
meta/episode_dynamics (E, D)  float32  columns named by its attrs["fields"]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import zarr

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
    attrs: Mapping[str, Any],
) -> None:
    """Write a whole dataset (overwriting `path`). `data[key]` is a list of per-episode arrays."""
    root = zarr.open_group(str(path), mode="w", zarr_format=3)
    root.attrs.update(dict(attrs))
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
    """Read access to a dataset store: `ds.array("state")`, `ds.episode_ends`, `ds.attrs`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.root = zarr.open_group(str(path), mode="r")
        self.attrs: dict[str, Any] = dict(self.root.attrs)
        self.episode_ends = np.asarray(self.root["meta/episode_ends"][...])

    def array(self, key: str) -> np.ndarray:
        return np.asarray(self.root[f"data/{key}"][...])

    @property
    def n_transitions(self) -> int:
        return int(self.episode_ends[-1]) if len(self.episode_ends) else 0

    @property
    def n_episodes(self) -> int:
        return len(self.episode_ends)

    def episode_slices(self) -> list[slice]:
        starts = np.concatenate([[0], self.episode_ends[:-1]])
        return [slice(int(s), int(e)) for s, e in zip(starts, self.episode_ends, strict=True)]
