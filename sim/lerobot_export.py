"""Export a collected dataset (sim.dataset's zarr layout) in LeRobot's dataset layout, v3.0:

    diffuseloco dataset export data/go1.zarr --format lerobot --out data/go1_lerobot

    meta/info.json                             codebase_version, fps, features, totals, paths
    meta/stats.json                            per feature: min, max, mean, std, count, q01..q99
    meta/tasks.parquet                         one task per expert gait ("trot gait", ...)
    meta/episodes/chunk-000/file-000.parquet   per episode: length, tasks, data file, index range
    data/chunk-CCC/file-FFF.parquet            frames: observation.state, observation.goal, action,
                                               timestamp, frame_index, episode_index, index,
                                               task_index

Written with pyarrow only, so exporting needs no `lerobot` install (which pins an older torch);
tests/sim/test_sim_lerobot_export.py loads the result with `lerobot`'s LeRobotDataset when present.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from protocol.spaces import GOAL_FIELDS, JOINT_NAMES, STATE_LAYOUT
from sim.dataset import HISTORY_ONLY_ID, LocomotionDataset

CODEBASE_VERSION = "v3.0"
FPS = 50  # control ticks per second (sim.env: 50 Hz actions)
CHUNKS_SIZE = 1000  # files per chunk folder (LeRobot's default)
MAX_FILE_FRAMES = 400_000  # frames per data file: ~100 MB at ~230 bytes a frame, LeRobot's default
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"


def state_names() -> list[str]:
    """One name per state dimension, e.g. `joint_pos.FR_hip`, `projected_gravity.x`."""
    names: list[str] = []
    for field, size in STATE_LAYOUT:
        parts = JOINT_NAMES if size == len(JOINT_NAMES) else ("x", "y", "z")[:size]
        names += [f"{field}.{p}" for p in parts]
    return names


def features() -> dict[str, dict[str, Any]]:
    """info.json's `features`: what each column of a data file holds."""
    vector = {
        "observation.state": state_names(),
        "observation.goal": list(GOAL_FIELDS),
        "action": list(JOINT_NAMES),
    }
    out: dict[str, dict[str, Any]] = {
        key: {"dtype": "float32", "shape": [len(names)], "names": names}
        for key, names in vector.items()
    }
    out["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for key in ("frame_index", "episode_index", "index", "task_index"):
        out[key] = {"dtype": "int64", "shape": [1], "names": None}
    return out


def feature_stats(values: np.ndarray) -> dict[str, list]:
    """LeRobot's per-feature statistics of `values` (N, D) or (N,), over the first axis."""
    v = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    stats: dict[str, list] = {
        "min": v.min(axis=0).tolist(),
        "max": v.max(axis=0).tolist(),
        "mean": v.mean(axis=0).tolist(),
        "std": v.std(axis=0).tolist(),
        "count": [len(v)],
    }
    for q in QUANTILES:
        stats[f"q{round(q * 100):02d}"] = np.quantile(v, q, axis=0).tolist()
    return stats


def _columns(ds: LocomotionDataset, tasks: np.ndarray) -> dict[str, np.ndarray]:
    """Every frame's column, in dataset order."""
    n = ds.n_transitions
    episode = np.repeat(np.arange(ds.n_episodes), np.diff(np.concatenate([[0], ds.episode_ends])))
    starts = np.concatenate([[0], ds.episode_ends[:-1]])
    frame = np.arange(n) - starts[episode]
    return {
        "observation.state": ds.array("state")[:n].astype(np.float32),
        "observation.goal": ds.array("goal")[:n].astype(np.float32),
        "action": ds.array("action")[:n].astype(np.float32),
        "timestamp": (frame / FPS).astype(np.float32),
        "frame_index": frame.astype(np.int64),
        "episode_index": episode.astype(np.int64),
        "index": np.arange(n, dtype=np.int64),
        "task_index": tasks[episode].astype(np.int64),
    }


def _table(cols: dict[str, np.ndarray], rows: slice) -> pa.Table:
    arrays = {}
    for key, col in cols.items():
        part = col[rows]
        if part.ndim == 2:
            flat = pa.array(part.reshape(-1), type=pa.float32())
            arrays[key] = pa.FixedSizeListArray.from_arrays(flat, part.shape[1])
        else:
            arrays[key] = pa.array(part)
    return pa.table(arrays)


def _tasks_table(tasks: list[str]) -> pa.Table:
    # LeRobot reads this with pandas: the task strings are the frame's index.
    table = pa.table(
        {"task_index": pa.array(range(len(tasks)), pa.int64()), "__index_level_0__": tasks}
    )
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
    }  # fmt: skip
    return table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})


def check_out_folder(zarr_path: str | Path, out: str | Path) -> None:
    """Refuse an `out` the export would destroy something in: the dataset itself, a folder that
    holds it, or an existing folder that is not an earlier export (only those are replaced)."""
    src, dst = Path(zarr_path).resolve(), Path(out).resolve()
    if dst == src or dst in src.parents or src in dst.parents:
        raise ValueError(
            f"--out {out} holds or lies inside the dataset {zarr_path}: choose another"
        )
    if dst.exists() and not dst.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder")
    if dst.is_dir() and any(dst.iterdir()) and not (dst / "meta" / "info.json").is_file():
        raise ValueError(
            f"--out {out} exists and is not a LeRobot export (no meta/info.json), so it is not "
            "replaced: remove it or choose another folder"
        )


def export_lerobot(
    zarr_path: str | Path, out: str | Path, robot_type: str = "unitree_go1"
) -> dict[str, Any]:
    """Write `zarr_path`'s episodes under `out` (an earlier export there is replaced, once the new
    one is whole); returns info.json."""
    check_out_folder(zarr_path, out)
    ds = LocomotionDataset(zarr_path)
    if ds.n_episodes == 0:
        raise ValueError(f"{zarr_path} holds no episodes")
    history_only = int((ds.array("expert_id") == HISTORY_ONLY_ID).sum())
    if history_only:
        # LeRobot has no per-frame "history only" mark: its trainers would learn these rows.
        raise ValueError(
            f"{zarr_path} holds {history_only} history-only rows (data/expert_id -1: handover ticks "
            "a policy acted in, or a recording's rows before its past is known), which a LeRobot "
            "trainer would take as targets; export a collection made without --handover-policy, "
            "or a recording that saw its episodes from tick 0."
        )
    out = Path(out)
    # Written beside `out` and swapped in at the end: a failure leaves an earlier export whole.
    partial = out.parent / f".{out.name}.partial"
    if partial.exists():
        shutil.rmtree(partial)
    try:
        info = _write_export(ds, partial, robot_type)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    partial.rename(out)
    return info


def _write_export(ds: LocomotionDataset, out: Path, robot_type: str) -> dict[str, Any]:
    (out / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    experts = list(ds.meta.expert_names or [])
    episode_expert = ds.episode_expert().astype(np.int64)
    names = [f"{experts[e]} gait" if e < len(experts) else f"expert {e}" for e in episode_expert]
    tasks = sorted(set(names))
    episode_task = np.array([tasks.index(n) for n in names], dtype=np.int64)
    cols = _columns(ds, episode_task)

    episodes: dict[str, list] = {k: [] for k in ("episode_index", "tasks", "length")}
    episodes.update({k: [] for k in ("data/chunk_index", "data/file_index")})
    episodes.update({k: [] for k in ("dataset_from_index", "dataset_to_index")})
    per_episode_stats: dict[str, list] = {}
    file_index, file_start, file_rows = 0, 0, 0
    slices = ds.episode_slices()
    for e, sl in enumerate(slices):
        if file_rows and file_rows + (sl.stop - sl.start) > MAX_FILE_FRAMES:
            file_index, file_start, file_rows = _flush(out, cols, file_index, file_start, sl.start)
        file_rows += sl.stop - sl.start
        episodes["episode_index"].append(e)
        episodes["tasks"].append([names[e]])
        episodes["length"].append(sl.stop - sl.start)
        episodes["data/chunk_index"].append(file_index // CHUNKS_SIZE)
        episodes["data/file_index"].append(file_index % CHUNKS_SIZE)
        episodes["dataset_from_index"].append(sl.start)
        episodes["dataset_to_index"].append(sl.stop)
        for key, col in cols.items():
            for stat, value in feature_stats(col[sl]).items():
                per_episode_stats.setdefault(f"stats/{key}/{stat}", []).append(value)
    _flush(out, cols, file_index, file_start, slices[-1].stop)
    episodes.update(per_episode_stats)
    episodes["meta/episodes/chunk_index"] = [0] * len(slices)
    episodes["meta/episodes/file_index"] = [0] * len(slices)
    pq.write_table(pa.table(episodes), out / EPISODES_PATH)
    pq.write_table(_tasks_table(tasks), out / "meta" / "tasks.parquet")
    stats = {key: feature_stats(col) for key, col in cols.items()}
    (out / "meta" / "stats.json").write_text(json.dumps(stats, indent=2))
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": ds.n_episodes,
        "total_frames": ds.n_transitions,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": FPS,
        "splits": {"train": f"0:{ds.n_episodes}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features(),
    }
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    return info


def _flush(out: Path, cols: dict[str, np.ndarray], index: int, start: int, stop: int):
    """Write frames [start, stop) as data file `index`; returns the next file's (index, start, 0)."""
    path = out / DATA_PATH.format(chunk_index=index // CHUNKS_SIZE, file_index=index % CHUNKS_SIZE)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(_table(cols, slice(start, stop)), path)
    return index + 1, stop, 0
