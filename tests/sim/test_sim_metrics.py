from __future__ import annotations

import numpy as np
import pytest

from sim.evaluation import metrics


def test_velocity_error_uses_mean_after_steady_time() -> None:
    t = np.arange(0, 10, 0.02)
    measured = np.where(t > 3.0, 0.45 + 0.1 * np.sin(20 * t), 0.0)
    assert metrics.velocity_error_pct(t, measured, 0.5) == pytest.approx(10.0, abs=0.5)
    assert metrics.rms_error(t, np.full_like(t, 0.6), 0.5) == pytest.approx(0.1)
    assert np.isnan(metrics.velocity_error_pct(t[:10], measured[:10], 0.5))
    assert metrics.tracked_quantity(np.array([0.3, 0.3, 0.27])) == "yaw_rate"
    assert metrics.tracked_quantity(np.array([0.5, 0.0, 0.27])) == "vx"


def test_stability() -> None:
    assert metrics.stability_pct([False, False, True, False]) == 75.0


def _pattern(offsets, duty=0.6, freq=2.5, seconds=6.0):
    t = np.arange(0, seconds, 0.02)
    phase = (freq * t[:, None] + np.array(offsets)[None, :]) % 1.0
    return t, phase < duty


@pytest.mark.parametrize(
    ("offsets", "gait", "duty"),
    [
        ((0, 0.5, 0.5, 0), "trot", 0.6),
        ((0, 0.5, 0, 0.5), "pace", 0.6),
        ((0, 0, 0.5, 0.5), "bound", 0.75),
        ((0, 0, 0, 0), "pronk", 0.8),
    ],
)
def test_gait_classification(offsets, gait: str, duty: float) -> None:
    t, contacts = _pattern(offsets, duty=duty)
    assert metrics.classify_gait(contacts) == gait
    assert metrics.gait_share(t, contacts) == {gait: 1.0}


def test_standing_is_not_a_gait() -> None:
    assert metrics.classify_gait(np.ones((100, 4), dtype=bool)) == "stand"


def test_window_gaits_follow_a_gait_change_and_the_dominant_gait_is_the_larger_share() -> None:
    t, trot = _pattern((0, 0.5, 0.5, 0), duty=0.6)
    _, pace = _pattern((0, 0.5, 0, 0.5), duty=0.6)
    half = len(t) // 2
    contacts = np.concatenate([trot[:half], pace[half:]])
    assert metrics.window_gaits(t, contacts) == ["trot"] * 3 + ["pace"] * 2  # 5 whole 1-s windows
    assert len(metrics.window_gaits(t, contacts, hop=0.5)) == 10  # starts 0, 0.5, ..., 4.5 s
    assert metrics.window_gaits(t[:10], contacts[:10]) == []  # shorter than a window
    assert metrics.dominant_gait({"trot": 0.25, "pace": 0.75}) == "pace"
    assert metrics.dominant_gait({}) == "none"
