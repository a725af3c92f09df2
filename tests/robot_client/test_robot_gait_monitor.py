"""The gait label telemetry carries: `classify_gait` over the last second of contacts."""

from __future__ import annotations

import numpy as np
import pytest

from robot_client.gait_monitor import GaitMonitor

PHASES = {  # FR, FL, RR, RL phase offsets
    "trot": (0.0, 0.5, 0.5, 0.0),
    "pace": (0.0, 0.5, 0.0, 0.5),
    "bound": (0.0, 0.0, 0.5, 0.5),
}


def _contacts(gait: str, ticks: int, period: int = 20, duty: float = 0.6) -> np.ndarray:
    phase = (np.arange(ticks)[:, None] / period + np.array(PHASES[gait])) % 1.0
    return phase < duty  # (T, 4)


@pytest.mark.parametrize("gait", sorted(PHASES))
def test_labels_the_gait_once_a_window_is_full(gait: str) -> None:
    monitor = GaitMonitor(window_ticks=50, every_ticks=10)
    labels = [monitor.push(c) for c in _contacts(gait, 120)]
    assert set(labels[:49]) == {""}
    assert labels[-1] == gait


def test_follows_a_change_of_gait_and_resets() -> None:
    monitor = GaitMonitor(window_ticks=50, every_ticks=10)
    for c in _contacts("trot", 60):
        monitor.push(c)
    assert monitor.gait == "trot"
    for c in np.ones((60, 4), dtype=bool):
        monitor.push(c)
    assert monitor.gait == "stand"
    monitor.reset()
    assert monitor.gait == "" and monitor.push([True] * 4) == ""


def test_bad_window_is_refused() -> None:
    with pytest.raises(ValueError, match="window_ticks"):
        GaitMonitor(window_ticks=2)
