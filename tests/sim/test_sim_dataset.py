"""A tiny collection has the trainer's layout and is deterministic for a seed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import zarr

from sim.collect import CollectConfig, collect
from sim.dataset import LocomotionDataset


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> tuple[Path, CollectConfig]:
    out = tmp_path_factory.mktemp("ds") / "tiny.zarr"
    cfg = CollectConfig(
        out=str(out),
        transitions=600,
        workers=2,
        seed=7,
        experts=("trot", "pace"),
        shard_size=300,
        episode_time=(2.0, 4.0),
    )
    collect(cfg, show_progress=False)
    return out, cfg


def test_layout(tiny) -> None:
    out, _ = tiny
    root = zarr.open_group(str(out), mode="r")
    n = 600
    for key, shape, dtype in [
        ("data/state", (n, 30), np.float32),
        ("data/action", (n, 12), np.float32),
        ("data/goal", (n, 3), np.float32),
        ("data/expert_id", (n,), np.int32),
        ("data/foot_contacts", (n, 4), np.uint8),
        ("data/base_lin_vel", (n, 3), np.float32),
        ("data/base_ang_vel_true", (n, 3), np.float32),
    ]:
        assert root[key].shape == shape and root[key].dtype == dtype, key
    ends = root["meta/episode_ends"][...]
    assert ends.dtype == np.int64 and ends[-1] == n and np.all(np.diff(ends) > 0)
    assert root["meta/episode_expert"].shape == ends.shape
    dyn = root["meta/episode_dynamics"]
    assert dyn.shape[0] == len(ends) and len(dyn.attrs["fields"]) == dyn.shape[1]
    attrs = dict(root.attrs)
    assert attrs["expert_names"] == ["trot", "pace"]
    assert attrs["action_mode"] == "absolute"
    assert len(attrs["stand_action"]) == 12
    assert set(attrs["pd_gains"]) == {"kp", "kd"}
    assert set(attrs["goal_ranges"]) == {"vx", "yaw_rate", "height"}
    assert attrs["control_dt"] == 0.02 and attrs["fingerprint"]
    summary = json.loads((out.parent / "summary.json").read_text())
    assert summary["transitions"] == n
    ds = LocomotionDataset(out)
    goals = ds.array("goal")
    eid = ds.array("expert_id")
    for sl, e in zip(ds.episode_slices(), root["meta/episode_expert"][...], strict=True):
        assert np.all(eid[sl] == e)
    assert np.all(goals[:, 2] >= 0.25) and np.all(goals[:, 2] <= 0.30)


def test_determinism_and_resume(tiny, tmp_path: Path) -> None:
    out, cfg = tiny
    other = tmp_path / "again.zarr"
    cfg2 = CollectConfig(**{**cfg.__dict__, "out": str(other), "workers": 1})
    collect(cfg2, show_progress=False)
    a, b = LocomotionDataset(out), LocomotionDataset(other)
    for key in ("state", "action", "goal"):
        np.testing.assert_array_equal(a.array(key), b.array(key))
    np.testing.assert_array_equal(a.episode_ends, b.episode_ends)
    # Rerun: every shard exists, nothing is generated again.
    summary = collect(cfg2, show_progress=False)
    assert summary["resumed_transitions"] == 600
