"""The heading hold: the yaw rate it measures from a state, and the goal it asks of the policy."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.spaces import STATE_DIM
from sim.heading_hold import HeadingHold, HeadingHoldConfig, world_yaw_rate

DT = 0.02


def state(gyro=(0.0, 0.0, 0.0), gravity=(0.0, 0.0, -1.0)) -> np.ndarray:
    s = np.zeros(STATE_DIM)
    s[24:27] = gravity
    s[27:30] = gyro
    return s


def test_world_yaw_rate_is_the_gyro_about_the_up_direction() -> None:
    assert world_yaw_rate(state(gyro=(0.1, -0.2, 0.3))) == pytest.approx(0.3)
    # Pitched 90 degrees nose-down: up is the body's -x, so a roll-axis rate is a yaw rate.
    assert world_yaw_rate(state(gyro=(0.4, 0.0, 0.0), gravity=(1.0, 0.0, 0.0))) == pytest.approx(
        -0.4
    )
    # Projected gravity with sensor noise is not unit length; only its direction counts.
    assert world_yaw_rate(state(gyro=(0.0, 0.0, 0.3), gravity=(0.0, 0.0, -0.9))) == pytest.approx(
        0.3
    )
    with pytest.raises(ValueError, match="shape"):
        world_yaw_rate(np.zeros(12))


def closed_loop_mean_yaw(gain: float, bias: float, goal_yaw: float, seconds: float = 20.0) -> float:
    """A plant that turns `bias` x faster than it is asked, after a 0.1 s first-order lag."""
    hold = HeadingHold(HeadingHoldConfig(gain=gain), DT)
    goal = np.array([0.3, goal_yaw, 0.27])
    yaw, measured = 0.0, []
    for _ in range(round(seconds / DT)):
        asked = hold.policy_goal(state(gyro=(0.0, 0.0, yaw)), goal)
        yaw += (bias * asked[1] - yaw) * DT / 0.1
        measured.append(yaw)
    return float(np.mean(measured[round(5.0 / DT) :]))


def test_the_hold_removes_a_steady_yaw_rate_bias() -> None:
    assert closed_loop_mean_yaw(0.0, 1.27, 0.3) == pytest.approx(0.381, abs=1e-3)  # the bias
    for bias in (0.8, 1.27):
        for goal_yaw in (0.3, -0.3):
            held = closed_loop_mean_yaw(1.0, bias, goal_yaw)
            assert abs(held - goal_yaw) / abs(goal_yaw) < 0.03, (bias, goal_yaw, held)


def test_the_correction_is_bounded_and_a_stop_resets_it() -> None:
    cfg = HeadingHoldConfig(gain=1.0, max_error=0.5, max_correction=0.15)
    hold = HeadingHold(cfg, DT)
    goal = np.array([0.0, 0.3, 0.27])
    for _ in range(500):  # the robot does not turn at all (held, or stuck)
        asked = hold.policy_goal(state(), goal)
    assert hold.error == pytest.approx(0.5)
    assert asked[1] == pytest.approx(0.45)
    np.testing.assert_array_equal(asked[[0, 2]], goal[[0, 2]])
    stop = np.array([0.0, 0.0, 0.27])
    np.testing.assert_array_equal(hold.policy_goal(state(gyro=(0, 0, 0.2)), stop), stop)
    assert hold.error == 0.0


def test_the_corrected_goal_stays_inside_the_checkpoint_range_and_gain_zero_is_off() -> None:
    hold = HeadingHold(HeadingHoldConfig(gain=1.0), DT, yaw_rate_range=(-0.4, 0.4))
    goal = np.array([0.2, 0.35, 0.27])
    for _ in range(300):
        asked = hold.policy_goal(state(), goal)
    assert asked[1] == pytest.approx(0.4)
    off = HeadingHold(HeadingHoldConfig(gain=0.0), DT)
    for _ in range(200):
        np.testing.assert_array_equal(off.policy_goal(state(), goal), goal)


def test_the_hold_waits_for_the_gait_and_changes_the_goal_slowly() -> None:
    cfg = HeadingHoldConfig(gain=1.0, settle_time=2.0, max_correction_rate=0.1)
    hold = HeadingHold(cfg, DT)
    goal = np.array([0.3, 0.3, 0.27])
    asked = np.array([hold.policy_goal(state(), goal)[1] for _ in range(500)])
    settle = round(2.0 / DT)
    np.testing.assert_array_equal(asked[:settle], 0.3)  # however much heading is owed
    assert np.max(np.abs(np.diff(asked))) <= 0.1 * DT + 1e-12
    assert asked[-1] == pytest.approx(0.45)
    hold.reset()
    assert hold.policy_goal(state(), goal)[1] == 0.3 and hold.correction == 0.0


@pytest.mark.parametrize(
    "field",
    ["gain", "dead_band", "max_error", "max_correction", "max_correction_rate", "settle_time"],
)
def test_bad_settings_are_refused(field: str) -> None:
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=field):
            HeadingHoldConfig(**{field: bad})


def test_the_goal_stays_still_through_a_strides_yaw_swing() -> None:
    """±0.4 rad/s at 2 Hz around the goal swings the heading by ±0.03 rad: inside the dead band."""
    hold = HeadingHold(HeadingHoldConfig(gain=1.0, dead_band=0.1), DT)
    goal = np.array([0.7, 0.0, 0.27])
    for i in range(500):
        yaw = 0.4 * np.sin(2 * np.pi * 2.0 * i * DT)
        np.testing.assert_array_equal(hold.policy_goal(state(gyro=(0, 0, yaw)), goal), goal)
    assert 0.0 < abs(hold.error) < 0.1
