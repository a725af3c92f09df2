"""A tiny collection has the trainer's layout and is deterministic for a seed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import zarr

from protocol.spaces import STATE_LAYOUT
from sim.collect import CollectConfig, ShardsMismatch, check_shards_belong, collect
from sim.dataset import DatasetAttrs, LocomotionDataset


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
    stop = (goals[:, 0] == 0) & (goals[:, 1] == 0)
    for sl, e in zip(ds.episode_slices(), root["meta/episode_expert"][...], strict=True):
        assert eid[sl][0] == e  # the episode's expert is its first one
        # The expert changes only where a stop ends.
        for k in np.flatnonzero(np.diff(eid[sl])) + 1:
            assert stop[sl][k - 1] and not stop[sl][k]
    assert np.all(goals[:, 2] >= 0.25) and np.all(goals[:, 2] <= 0.30)


# The root attrs of format diffuseloco-replay-v1 as `diffuseloco collect` wrote them before the
# layout had one owner: the keys a dataset on disk carries.
COLLECT_ATTRS = {
    "expert_names", "state_layout", "goal_fields", "action_mode", "stand_action", "pd_gains",
    "goal_ranges", "expert_goal_ranges", "default_goal", "fingerprint", "switch_at_stops", "seed",
    "control_dt", "format",
}  # fmt: skip


def test_collected_attrs_keep_the_format_and_read_back_unchanged(tiny) -> None:
    out, cfg = tiny
    raw = dict(zarr.open_group(str(out), mode="r").attrs)
    assert set(raw) == COLLECT_ATTRS and raw["format"] == "diffuseloco-replay-v1"
    meta = LocomotionDataset(out).meta
    assert meta.to_attrs() == raw and meta.extra == {}
    assert meta.fingerprint == cfg.fingerprint() and meta.seed == cfg.seed
    assert meta.state_layout == [[name, size] for name, size in STATE_LAYOUT]
    from trainer.dataset import load_zarr

    assert load_zarr(out).meta == meta


def test_dataset_attrs_round_trip_keeps_unknown_and_absent_keys() -> None:
    """A hand-made or older store: missing keys stay missing, keys the type does not name survive."""
    raw = {"stand_action": np.zeros(2, np.float32), "pd_gains": {"kp": 40.0}, "note": [1, 2]}
    meta = DatasetAttrs.from_attrs(raw)
    assert meta.stand_action == [0.0, 0.0] and meta.expert_names is None
    assert meta.extra == {"note": [1, 2]}
    assert meta.to_attrs() == {"stand_action": [0.0, 0.0], "pd_gains": {"kp": 40.0}, "note": [1, 2]}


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
    # Another collection into the same shards is refused before it merges them as its own.
    with pytest.raises(ShardsMismatch, match="another collection"):
        collect(CollectConfig(**{**cfg2.__dict__, "seed": 8}), show_progress=False)
    assert LocomotionDataset(other).meta.fingerprint == cfg.fingerprint()


def test_unstamped_shards_are_stamped_then_checked(tmp_path: Path) -> None:
    cfg = CollectConfig(out=str(tmp_path / "old.zarr"), transitions=100, shard_size=100)
    folder = tmp_path / "old.zarr.shards"
    folder.mkdir()
    (folder / "shard_00000.npz").write_bytes(b"")  # left by a version without stamps
    check_shards_belong(cfg)
    assert (folder / "fingerprint").read_text().strip() == cfg.fingerprint()
    with pytest.raises(ShardsMismatch):
        check_shards_belong(CollectConfig(**{**cfg.__dict__, "transitions": 200}))


def test_stops_and_switches_between_experts(tmp_path: Path) -> None:
    """With frequent stops the data holds stands (all feet down) and experts that change there."""
    out = tmp_path / "stops.zarr"
    cfg = CollectConfig(
        out=str(out),
        transitions=3000,
        workers=2,
        seed=3,
        experts=("trot", "pace"),
        shard_size=1500,
        episode_time=(8.0, 12.0),
        goal_interval=(1.0, 2.0),
        stop_probability=0.6,
        stop_time=(2.0, 2.5),
    )
    collect(cfg, show_progress=False)
    ds = LocomotionDataset(out)
    goals, eid = ds.array("goal"), ds.array("expert_id")
    contacts = ds.array("foot_contacts").astype(bool)
    stop = (goals[:, 0] == 0) & (goals[:, 1] == 0)
    assert 0.2 < stop.mean() < 0.6
    # The last 0.2 s of every stop segment that ends inside an episode stand on four feet.
    starts = set(np.concatenate([[0], ds.episode_ends[:-1]]).tolist())
    ends = [e for e in np.flatnonzero(stop[:-1] & ~stop[1:]) if e + 1 not in starts]
    assert len(ends) >= 3
    assert all(contacts[e - 10 : e + 1].all() for e in ends)
    switches = np.flatnonzero(np.diff(eid)) + 1
    inside = [k for k in switches if k not in starts]
    assert inside, "no expert switch after a stop"
    assert ds.attrs["switch_at_stops"] is True
    from trainer.dataset import load_zarr

    with pytest.raises(ValueError, match="inside episodes"):
        load_zarr(out, ("trot",))


def test_episodes_can_begin_standing_for_a_stop_length(tiny, tmp_path: Path) -> None:
    """With `first_stop_probability` 1 every episode stands still from tick 0 for a `stop_time`
    draw, then walks off; the default draws nothing for it and keeps the fingerprint."""
    _, cfg = tiny
    out = tmp_path / "first_stop.zarr"
    standing = CollectConfig(
        **{
            **cfg.__dict__,
            "out": str(out),
            "episode_time": (4.0, 5.0),
            "stop_time": (1.5, 2.0),
            "first_stop_probability": 1.0,
        }
    )
    assert standing.fingerprint() != cfg.fingerprint()
    assert "first_stop_probability" not in json.dumps(LocomotionDataset(tiny[0]).attrs)
    collect(standing, show_progress=False)
    ds = LocomotionDataset(out)
    goals, contacts = ds.array("goal"), ds.array("foot_contacts").astype(bool)
    speed = np.linalg.norm(ds.array("base_lin_vel")[:, :2], axis=1)
    starts = np.concatenate([[0], ds.episode_ends[:-1]])
    for start, end in zip(starts, ds.episode_ends, strict=True):
        stop = (goals[start:end, 0] == 0) & (goals[start:end, 1] == 0)
        # The first moving goal's tick (a shard's cut episode may end while standing).
        first_walk = len(stop) if stop.all() else int(np.argmin(stop))
        assert stop[:first_walk].all() and first_walk <= 100  # at most 2 s of standing
        assert first_walk >= 75 or first_walk == len(stop)  # at least 1.5 s, unless cut
        assert contacts[start + 25 : start + first_walk].all()  # four feet down after 0.5 s
        assert speed[start + 25 : start + first_walk].max() < 0.05
    assert (np.diff(np.concatenate([[0], ds.episode_ends])) > 100).any()  # one walked off


def test_a_first_stop_out_of_range_is_refused() -> None:
    with pytest.raises(ValueError, match="first_stop_probability"):
        CollectConfig(out="x", transitions=10, first_stop_probability=1.5)


def test_action_noise_episodes_record_their_noise_level(tiny, tmp_path: Path) -> None:
    from sim.randomization import DynamicsRanges

    _, cfg = tiny
    out = tmp_path / "noisy.zarr"
    noisy = CollectConfig(
        **{
            **cfg.__dict__,
            "out": str(out),
            "ranges": DynamicsRanges(action_noise_probability=1.0),
        }
    )
    assert noisy.fingerprint() != cfg.fingerprint()
    collect(noisy, show_progress=False)
    ds = LocomotionDataset(out)
    dyn = ds.root["meta/episode_dynamics"]
    levels = np.asarray(dyn[...])[:, list(dyn.attrs["fields"]).index("action_noise_std")]
    assert len(levels) == ds.n_episodes and ((levels >= 0.02) & (levels <= 0.08)).all()
    # The noise reaches the plant (test_sim_env checks it is not in the commanded action), so
    # the trajectories differ from the noise-free collection of the same seed.
    clean = LocomotionDataset(tiny[0])
    n = min(100, len(clean.array("state")))
    assert not np.allclose(clean.array("state")[:n], ds.array("state")[:n])


def test_collect_settings_set_stop_lengths_and_first_stops() -> None:
    from sim.cli import CollectSettings, SettingsError

    cfg = CollectSettings(out="x.zarr", stop_time="1,8", first_stop_probability=0.25)
    assert cfg.collect_config().stop_time == (1.0, 8.0)
    assert cfg.collect_config().first_stop_probability == 0.25
    assert CollectSettings(out="x.zarr").collect_config().stop_time == (1.0, 3.0)
    for bad in ({"stop_time": "8"}, {"stop_time": "3,1"}, {"first_stop_probability": -0.1}):
        with pytest.raises((ValueError, SettingsError), match="stop"):
            CollectSettings(out="x.zarr", **bad)
