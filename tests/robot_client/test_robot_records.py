"""The run summary's latency series stay bounded however long the robot runs."""

from __future__ import annotations

from robot_client.records import LATENCY_WINDOW, RunSummary


def test_latency_series_keep_only_the_last_window() -> None:
    summary = RunSummary(robot_id="go1", lockstep=False, realtime_factor=1.0)
    for i in range(LATENCY_WINDOW + 1000):
        summary.latencies_ms.append(1000.0 if i < 1000 else 2.0)
        summary.server_ms.append(1.0)
    assert len(summary.latencies_ms) == len(summary.server_ms) == LATENCY_WINDOW
    # The 1000 oldest (slow) replies have left the window.
    assert summary.latency_percentiles() == {"p50": 2.0, "p90": 2.0, "p99": 2.0, "max": 2.0}
    assert summary.as_dict()["server_ms"]["max"] == 1.0
