"""Delayed-input windows: exact indices and padding on hand-made episodes, zarr loading, split."""

from __future__ import annotations

import numpy as np
import pytest

from trainer.dataset import LocomotionDataset, WindowSampler, load_zarr, split_episodes

STAND = -1.0


def _hand_made() -> LocomotionDataset:
    # Two episodes of lengths 4 and 3; every value encodes its global row (state r = r, action
    # r = 100 + r, goal r = 200 + r), so gathered values read back as indices.
    n = 7
    rows = np.arange(n, dtype=np.float32)[:, None]
    return LocomotionDataset(
        states=np.repeat(rows, 2, axis=1),
        actions=100 + rows,
        goals=200 + rows,
        episode_ends=np.array([4, 7]),
        stand_action=np.array([STAND], dtype=np.float32),
    )


def test_window_indices_and_padding_exact() -> None:
    data = _hand_made()
    sampler = WindowSampler(data, np.array([0, 1]), history=3, horizon=2)
    # Targets t = 1..3 in episode 0 (rows 0-3) and t = 1..2 in episode 1 (rows 4-6).
    assert len(sampler) == 5
    batch = {k: v.numpy() for k, v in sampler.batch(np.arange(5)).items()}
    # Episode 0, t=1: tokens k = -2, -1, 0 -> all token 0 = (s_0, a_-1); goals g_0; targets a_1, a_2.
    np.testing.assert_array_equal(batch["state"][0, :, 0], [0, 0, 0])
    np.testing.assert_array_equal(batch["prev_action"][0, :, 0], [STAND, STAND, STAND])
    np.testing.assert_array_equal(batch["goal"][0, :, 0], [200, 200, 200])
    np.testing.assert_array_equal(batch["action"][0, :, 0], [101, 102])
    # t=2: k = -1, 0, 1 -> s (0, 0, 1), a_{k-1} (stand, stand, a_0).
    np.testing.assert_array_equal(batch["state"][1, :, 0], [0, 0, 1])
    np.testing.assert_array_equal(batch["prev_action"][1, :, 0], [STAND, STAND, 100])
    np.testing.assert_array_equal(batch["action"][1, :, 0], [102, 103])
    # t=3 (last tick): k = 0, 1, 2; the second target is past the end -> repeats a_3.
    np.testing.assert_array_equal(batch["state"][2, :, 0], [0, 1, 2])
    np.testing.assert_array_equal(batch["prev_action"][2, :, 0], [STAND, 100, 101])
    np.testing.assert_array_equal(batch["goal"][2, :, 0], [200, 201, 202])
    np.testing.assert_array_equal(batch["action"][2, :, 0], [103, 103])
    # Episode 1 never reads episode 0's rows: t=1 pads with its own token 0 (row 4).
    np.testing.assert_array_equal(batch["state"][3, :, 0], [4, 4, 4])
    np.testing.assert_array_equal(batch["prev_action"][3, :, 0], [STAND, STAND, STAND])
    np.testing.assert_array_equal(batch["action"][3, :, 0], [105, 106])
    np.testing.assert_array_equal(batch["state"][4, :, 0], [4, 4, 5])
    np.testing.assert_array_equal(batch["prev_action"][4, :, 0], [STAND, STAND, 104])
    np.testing.assert_array_equal(batch["action"][4, :, 0], [106, 106])


def test_window_matches_the_robot_request_timing() -> None:
    # Long history inside an episode: tokens (s_k, a_{k-1}) for k = t-h .. t-1, targets a_t..
    data = _hand_made()
    idx = WindowSampler(data, np.array([0]), history=2, horizon=1).indices(np.array([2]))
    np.testing.assert_array_equal(idx["state"], [[1, 2]])
    np.testing.assert_array_equal(idx["prev_action"], [[0, 1]])
    np.testing.assert_array_equal(idx["action"], [[3]])


def test_epoch_order_is_seeded_and_sharded() -> None:
    sampler = WindowSampler(_hand_made(), np.array([0, 1]), history=3, horizon=2)
    a, b = sampler.epoch_order(0, 0), sampler.epoch_order(0, 0)
    np.testing.assert_array_equal(a, b)
    shards = [sampler.epoch_order(0, 0, rank=r, world=2) for r in range(2)]
    np.testing.assert_array_equal(np.sort(np.concatenate(shards)), np.arange(len(sampler)))


def test_split_is_seeded_by_episode() -> None:
    train, val = split_episodes(20, 0.2, seed=3)
    assert len(val) == 4 and set(train).isdisjoint(val) and len(train) + len(val) == 20
    np.testing.assert_array_equal(split_episodes(20, 0.2, seed=3)[1], val)
    assert len(split_episodes(1, 0.2, seed=0)[1]) == 0


def test_load_zarr_layout(synthetic_zarr) -> None:
    data = load_zarr(synthetic_zarr)
    assert data.states.shape == (512, 30) and data.actions.shape == (512, 12)
    assert data.info()["fingerprint"] == "synthetic-test"
    assert data.info()["pd_gains"] == {"kp": 40.0, "kd": 1.0}


def test_dataset_rejects_inconsistent_episode_ends() -> None:
    d = _hand_made()
    with pytest.raises(ValueError, match="episode_ends"):
        LocomotionDataset(d.states, d.actions, d.goals, np.array([4, 6]), d.stand_action)


def test_start_windows_are_repeated_and_nothing_else(synthetic_zarr) -> None:
    from trainer.dataset import WindowSampler, load_zarr

    data = load_zarr(synthetic_zarr)
    episodes = np.arange(data.num_episodes)
    plain = WindowSampler(data, episodes, 8, 4)
    boosted = WindowSampler(data, episodes, 8, 4, start_ticks=5, start_repeats=3)
    early = int((plain._t <= 5).sum())
    assert early == 5 * data.num_episodes
    assert len(boosted) == len(plain) + 3 * early
    # Every extra window is an exact copy of an early one.
    extra = boosted.indices(np.arange(len(plain), len(boosted)))
    assert np.all(boosted._t[len(plain) :] <= 5)
    first = plain.indices(np.flatnonzero(plain._t <= 5))
    assert {tuple(r) for r in extra["action"]} == {tuple(r) for r in first["action"]}


def test_expert_subset_keeps_whole_episodes(tmp_path) -> None:
    import zarr

    from tests.support.datasets import synthetic_episodes, write_replay_zarr
    from trainer.dataset import load_zarr

    arrays = synthetic_episodes(num_episodes=4, length=16)
    path = write_replay_zarr(tmp_path / "two.zarr", arrays)
    root = zarr.open_group(str(path), mode="r+")
    root["meta"].create_array("episode_expert", data=np.array([0, 1, 0, 1], dtype=np.int32))
    root.attrs["expert_names"] = ["trot", "pace"]
    root.attrs["expert_goal_ranges"] = {
        "trot": {"vx": [0.0, 0.8], "yaw_rate": [-0.5, 0.5], "height": [0.25, 0.3]},
        "pace": {"vx": [0.1, 0.6], "yaw_rate": [-0.4, 0.4], "height": [0.25, 0.3]},
    }
    subset = load_zarr(path, ("pace",))
    np.testing.assert_array_equal(subset.episode_ends, [16, 32])
    np.testing.assert_array_equal(subset.states[:16], arrays["state"][16:32])
    # Pace's own range, widened down to the stand (0 m/s) that every episode starts and stops at,
    # so the checkpoint can export and accept its default goal.
    assert subset.attrs["goal_ranges"]["vx"] == [0.0, 0.6]
    assert subset.attrs["goal_ranges"]["yaw_rate"] == [-0.4, 0.4]
    assert subset.fingerprint.endswith(":pace")
    with pytest.raises(ValueError, match="not in"):
        load_zarr(path, ("bound",))


def test_ticks_since_restart_counts_from_starts_and_resumes() -> None:
    from trainer.dataset import ticks_since_restart

    goals = np.tile([0.5, 0.0, 0.27], (12, 1))
    goals[4:7, :2] = 0.0  # a stop at rows 4-6; row 7 asks to walk again
    since = ticks_since_restart(goals, np.array([0, 9]))
    big = np.iinfo(np.int64).max // 2
    np.testing.assert_array_equal(since, [big, 1, 2, 3, 4, 5, 6, 7, 1, big, 1, 2])


def _stop_and_resume(expert_ids: np.ndarray | None = None) -> LocomotionDataset:
    # One 20-row episode: walk, stop at rows 8-11, row 12 resumes.
    from sim.dataset import DatasetAttrs

    n = 20
    goals = np.tile([0.5, 0.0, 0.27], (n, 1)).astype(np.float32)
    goals[8:12, :2] = 0.0
    return LocomotionDataset(
        states=np.zeros((n, 2), np.float32),
        actions=np.arange(n, dtype=np.float32)[:, None],
        goals=goals,
        episode_ends=np.array([n]),
        stand_action=np.array([-1.0], np.float32),
        meta=DatasetAttrs(expert_names=["trot", "pace"]),
        expert_ids=expert_ids,
    )


def test_resume_windows_are_oversampled_like_starts() -> None:
    data = _stop_and_resume()
    plain = WindowSampler(data, np.array([0]), 3, 2)
    boosted = WindowSampler(data, np.array([0]), 3, 2, start_ticks=2, start_repeats=1)
    extra = boosted._t[len(plain) :]
    assert sorted(extra.tolist()) == [1, 2, 13, 14]


def test_start_windows_get_their_experts_copies() -> None:
    expert_ids = np.zeros(20, np.int32)
    expert_ids[12:] = 1  # trot until the stop, pace after it
    data = _stop_and_resume(expert_ids)
    plain = WindowSampler(data, np.array([0]), 3, 2)
    weighted = WindowSampler(
        data, np.array([0]), 3, 2, start_ticks=2, start_repeats=1, start_expert_repeats={"pace": 3}
    )
    extra = weighted._t[len(plain) :]
    # The episode start (t 1, 2: trot) keeps start_repeats; the resume (t 13, 14: pace) gets 3.
    assert sorted(extra.tolist()) == [1, 2] + [13] * 3 + [14] * 3
    with pytest.raises(ValueError, match="not \\['bound'\\]"):
        WindowSampler(data, np.array([0]), 3, 2, start_ticks=2, start_expert_repeats={"bound": 1})
    with pytest.raises(ValueError, match="no per-row expert ids"):
        WindowSampler(
            _stop_and_resume(), np.array([0]), 3, 2, start_ticks=2, start_expert_repeats={"pace": 1}
        )


def test_load_zarr_reads_the_rows_expert_ids(synthetic_zarr) -> None:
    data = load_zarr(synthetic_zarr)
    assert data.expert_ids is not None and data.expert_ids.shape == (data.states.shape[0],)
