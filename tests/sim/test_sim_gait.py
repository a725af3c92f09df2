from __future__ import annotations

import numpy as np
import pytest

from sim.experts.gait import (
    GAITS,
    PACE,
    TROT,
    GaitSpec,
    PhaseScheduler,
    matching_phase,
    scheduled_feet,
)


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


@pytest.mark.parametrize("name", sorted(GAITS))
def test_scheduled_feet_follow_the_clock(name: str) -> None:
    """Lift is zero exactly in stance; a stance foot moves back along its stride, a swing foot
    forward from lift-off (-0.5) to touch-down (+0.5); the lift rate is the lift's derivative."""
    gait = GAITS[name]
    phases = np.arange(2000) / 2000
    lift, rate, along = scheduled_feet(gait, phases)
    clock = PhaseScheduler(gait)
    for i in range(0, 2000, 7):
        clock.reset(phases[i])
        stance, progress = clock.stance(), clock.progress()
        assert np.all(lift[i][stance] == 0.0) and np.all(rate[i][stance] == 0.0)
        mid_swing = ~stance & (progress > 0.01) & (progress < 0.99)
        assert np.all(lift[i][mid_swing] > 0.0)
        np.testing.assert_allclose(along[i][stance], 0.5 - progress[stance])
    assert along.min() >= -0.5 - 1e-9 and along.max() <= 0.5 + 1e-9
    dt = 1.0 / (2000 * gait.frequency)
    swing = (lift[:-1] > 0) & (lift[1:] > 0)
    np.testing.assert_allclose(np.diff(lift, axis=0)[swing], (rate[:-1] * dt)[swing], atol=2e-4)


@pytest.mark.parametrize("name", sorted(GAITS))
@pytest.mark.parametrize("phase", [0.03, 0.27, 0.5, 0.71, 0.96])
def test_matching_phase_recovers_the_clock_from_its_own_feet(name: str, phase: float) -> None:
    """Fed the feet its own plan puts at a phase (lift, rate, reach at 0.5 m/s), it returns that
    phase: the reach tells the pair that has just landed from the pair about to lift, where all four
    feet are down and the lifts alone cannot."""
    gait = GAITS[name]
    speed = 0.5
    lift, rate, along = scheduled_feet(gait, np.array(phase))
    reach = along * speed * gait.stance_time
    found = matching_phase(gait, lift, rate, reach, speed, resolution=400)
    assert min(abs(found - phase), 1.0 - abs(found - phase)) <= 1.0 / 400 + 1e-9
