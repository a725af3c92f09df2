"""What a run and a recording leave behind: bounded latency series however long the robot runs,
and recorded episodes that never pretend to start at a reset."""

from __future__ import annotations

import numpy as np

from protocol.codec import MAX_HISTORY
from protocol.messages import RobotState
from protocol.spaces import ACTION_DIM, STATE_DIM
from robot_client.recorder import EpisodeRecorder
from robot_client.records import LATENCY_WINDOW, RunSummary
from sim.dataset import HISTORY_ONLY_ID
from trainer.dataset import WindowSampler, load_zarr


def test_latency_series_keep_only_the_last_window() -> None:
    summary = RunSummary(robot_id="go1", lockstep=False, realtime_factor=1.0)
    for i in range(LATENCY_WINDOW + 1000):
        summary.latencies_ms.append(1000.0 if i < 1000 else 2.0)
        summary.server_ms.append(1.0)
    assert len(summary.latencies_ms) == len(summary.server_ms) == LATENCY_WINDOW
    # The 1000 oldest (slow) replies have left the window.
    assert summary.latency_percentiles() == {"p50": 2.0, "p90": 2.0, "p99": 2.0, "max": 2.0}
    assert summary.as_dict()["server_ms"]["max"] == 1.0


def test_recordings_joined_after_tick_0_are_history_until_their_past_is_known(tmp_path) -> None:
    # Ticks 40-44 (the recorder joined late), a lost sample, then 46-119; and a whole episode.
    recorder = EpisodeRecorder()
    for episode, ticks in ((1, [*range(40, 45), *range(46, 120)]), (2, range(0, 80))):
        for t in ticks:
            recorder.add_state(
                RobotState(
                    "go1",
                    episode,
                    t,
                    float(t),
                    np.full(STATE_DIM, t, np.float32),
                    np.full(ACTION_DIM, t, np.float32),
                    np.array([0.5, 0.0, 0.27], np.float32),
                )
            )
    recorder.write(tmp_path / "rec.zarr")
    data = load_zarr(tmp_path / "rec.zarr")
    np.testing.assert_array_equal(data.episode_ends, [5, 79, 159])
    ids = data.expert_ids
    assert (ids[:5] == HISTORY_ONLY_ID).all()  # shorter than MAX_HISTORY: all history
    assert (ids[5 : 5 + MAX_HISTORY] == HISTORY_ONLY_ID).all() and (
        ids[5 + MAX_HISTORY : 79] == 0
    ).all()
    assert (ids[79:] == 0).all()  # started at tick 0: every row a target
    sampler = WindowSampler(data, np.arange(3), history=16, horizon=4)
    rows = sampler.indices(np.arange(len(sampler)))
    # No window of a late-joined episode reaches before its first row: no stand-pose padding.
    late = rows["action"][:, 0] < 79
    assert (rows["prev_action"][late] != data.actions.shape[0]).all()
    assert len(sampler) == (74 - MAX_HISTORY) + 79
