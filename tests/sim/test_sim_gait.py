from __future__ import annotations

import numpy as np
import pytest

from sim.experts.gait import GAITS, PACE, TROT, GaitSpec, PhaseScheduler


def test_trot_pairs_diagonals() -> None:
    clock = PhaseScheduler(TROT)
    for _ in range(100):
        clock.advance(0.02)
        s = clock.stance()  # FR FL RR RL
        assert s[0] == s[3] and s[1] == s[2]


def test_pace_pairs_lateral_legs_and_duty() -> None:
    clock = PhaseScheduler(PACE)
    stance = []
    for _ in range(1000):
        clock.advance(0.001)
        s = clock.stance()
        assert s[0] == s[2] and s[1] == s[3]
        stance.append(s)
    assert np.mean(stance) == pytest.approx(PACE.duty, abs=0.02)


def test_progress_and_period() -> None:
    clock = PhaseScheduler(TROT)
    clock.advance(0.5 * TROT.duty / TROT.frequency)
    assert clock.progress()[0] == pytest.approx(0.5)
    clock.reset()
    clock.advance(1.0 / TROT.frequency)
    assert clock.phase == pytest.approx(0.0, abs=1e-9) or clock.phase == pytest.approx(1.0)
    assert set(GAITS) == {"trot", "pace", "bound", "pronk"}


def test_gait_spec_validates() -> None:
    with pytest.raises(ValueError, match="duty"):
        GaitSpec("x", (0, 0, 0, 0), 2.0, 1.2, 0.05, 0.0)
    with pytest.raises(ValueError, match="start_phase"):
        GaitSpec("x", (0, 0, 0, 0), 2.0, 0.5, 0.05, 0.0, start_phase=1.0)


@pytest.mark.parametrize("name", ["trot", "pace", "bound"])
def test_first_swing_starts_at_the_first_tick(name: str) -> None:
    """From the start phase, one leg pair is in swing after the first 50 Hz tick: the start leaves
    the stand at once instead of creeping near it (the stand fixed point of issue 4)."""
    gait = GAITS[name]
    clock = PhaseScheduler(gait, gait.start_phase)
    clock.advance(0.02)
    swing = ~clock.stance()
    assert swing.sum() == 2
    assert np.all(clock.progress()[swing] * gait.swing_time <= 0.02 + 1e-9)  # a fresh swing
