"""What a run and a recording leave behind: bounded latency series however long the robot runs,
and recorded episodes that never pretend to start at a reset."""

from __future__ import annotations

import numpy as np
import zarr

from protocol.codec import MAX_HISTORY
from protocol.messages import RobotState, Telemetry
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


def _state(episode: int, tick: int, fill: float = 0.0) -> RobotState:
    """Robot go1's state sample of `tick`, every entry `fill`, walking at 0.5 m/s."""
    return RobotState(
        "go1",
        episode,
        tick,
        float(tick),
        np.full(STATE_DIM, fill, np.float32),
        np.full(ACTION_DIM, fill, np.float32),
        np.array([0.5, 0.0, 0.27], np.float32),
    )


def test_recordings_joined_after_tick_0_are_history_until_their_past_is_known(tmp_path) -> None:
    # Ticks 40-44 (the recorder joined late), a lost sample, then 46-119; and a whole episode.
    recorder = EpisodeRecorder()
    for episode, ticks in ((1, [*range(40, 45), *range(46, 120)]), (2, range(0, 80))):
        for t in ticks:
            recorder.add_state(_state(episode, t, fill=t))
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


def _telemetry(tick: int, vx: float) -> Telemetry:
    return Telemetry(
        robot_id="go1",
        tick=tick,
        time=float(tick),
        base_lin_vel=np.array([vx, 0.0, 0.0], np.float32),
        base_ang_vel=np.zeros(3, np.float32),
        goal=np.array([0.5, 0.0, 0.27], np.float32),
        contacts=[True, False, False, True],
        mode="policy",
        latency_ms=1.0,
        deadline_misses=0,
    )


def test_each_row_gets_its_own_episodes_telemetry(tmp_path) -> None:
    # The robot publishes each tick's state, then its telemetry; episode 1 restarts the ticks at 0.
    # Its rows must carry its own telemetry, never what episode 0 sent for the same tick.
    recorder = EpisodeRecorder()
    for episode, vx, ticks in ((0, 1.11, range(30)), (1, 2.22, range(20))):
        for t in ticks:
            recorder.add_state(_state(episode, t))
            if not (episode == 1 and t == 7):  # one telemetry sample of episode 1 lost
                recorder.add_telemetry(_telemetry(t, vx))
    recorder.write(tmp_path / "rec.zarr")
    lin_vel = zarr.open_group(str(tmp_path / "rec.zarr"), mode="r")["data/base_lin_vel"][:, 0]
    np.testing.assert_allclose(lin_vel[:30], 1.11, rtol=1e-6)
    expected = np.full(20, 2.22, np.float32)
    expected[7] = 0.0  # no telemetry for that tick: zeros, as the store's attrs say
    np.testing.assert_allclose(lin_vel[30:], expected, rtol=1e-6)
