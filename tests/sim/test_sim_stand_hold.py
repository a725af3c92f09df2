"""The stand hold: when it takes the stand over, the targets it gives, and how it lets go."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocol import go1
from protocol.spaces import STATE_DIM, state_slice
from sim.stand_hold import StandHold, StandHoldConfig, StandPose, joint_limits, reentry_weight

STAND = np.asarray(go1.HOME_POSE, dtype=np.float64)
STOP = np.array([0.0, 0.0, 0.27])
WALK = np.array([0.5, 0.0, 0.27])
POLICY = STAND + 0.2  # what the policy asks for every tick: far from the stand pose
KP = 20.0
DT = 0.02


def state(joint_pos: np.ndarray = STAND, joint_vel: np.ndarray | None = None) -> np.ndarray:
    s = np.zeros(STATE_DIM)
    s[state_slice("joint_pos")] = joint_pos
    s[state_slice("joint_vel")] = 0.0 if joint_vel is None else joint_vel
    return s


def hold(after: float, **kwargs) -> StandHold:
    return StandHold(StandHoldConfig(after=after, **kwargs), StandPose.go1(KP), DT)


def run(h: StandHold, goals, joint_pos: np.ndarray = STAND) -> tuple[list[np.ndarray], list[bool]]:
    actions, held = [], []
    for goal in goals:
        action, is_hold = h.act(goal, state(joint_pos), POLICY)
        actions.append(action)
        held.append(is_hold)
    return actions, held


def test_stand_targets_blend_to_the_stand_add_damping_and_stay_in_range() -> None:
    stand = StandPose.go1(KP)
    low, high = joint_limits()
    np.testing.assert_array_equal(stand.pose, STAND)
    entry = STAND + 0.1
    zero = np.zeros(12)
    np.testing.assert_allclose(stand.targets(entry, 5, 10, zero, 1.0), STAND + 0.05)
    np.testing.assert_allclose(stand.targets(entry, 30, 10, zero, 1.0), STAND)
    vel = np.full(12, 2.0)  # the fold-in: -c/kp per rad/s of joint speed
    np.testing.assert_allclose(
        stand.targets(STAND, 10, 10, vel, 1.0), np.clip(STAND - 0.1, low, high)
    )
    far = stand.targets(STAND + 10.0, 1, 10, zero, 0.0)
    assert np.all(far <= high) and np.all(far >= low)


@pytest.mark.parametrize("kp", [0.0, -1.0, math.nan])
def test_a_stand_pose_needs_a_positive_stiffness_and_twelve_joints(kp: float) -> None:
    low, high = joint_limits()
    with pytest.raises(ValueError, match="kp"):
        StandPose(STAND, kp, low, high)
    with pytest.raises(ValueError, match="pose"):
        StandPose(STAND[:6], 20.0, low, high)


def test_reentry_weight_rises_to_one_after_the_blended_ticks() -> None:
    assert [reentry_weight(k, 3) for k in (1, 2, 3, 4, 9)] == [0.25, 0.5, 0.75, 1.0, 1.0]
    assert reentry_weight(1, 0) == 1.0


def test_off_passes_the_policy_through_and_never_holds() -> None:
    h = hold(0.0)
    actions, held = run(h, [STOP] * 200)
    assert not any(held) and not h.enabled and h.holds == 0
    for a in actions:
        np.testing.assert_array_equal(a, POLICY)


def test_it_takes_over_after_the_stop_has_lasted_and_moves_to_the_stand() -> None:
    """after 0.1 s = 5 ticks of stop goal; the targets then go from the measured pose to the
    stand over blend_ticks and stay there."""
    h = hold(0.1, blend_ticks=4)
    entry = STAND + 0.08
    actions, held = run(h, [STOP] * 12, joint_pos=entry)
    assert held == [False] * 4 + [True] * 8 and h.holds == 1
    for a in actions[:4]:
        np.testing.assert_array_equal(a, POLICY)
    np.testing.assert_allclose(actions[4], entry + 0.25 * (STAND - entry))  # entry pose at tick 5
    np.testing.assert_allclose(actions[-1], STAND)


def test_a_moving_goal_before_the_delay_restarts_it() -> None:
    h = hold(0.1)
    _, held = run(h, [STOP] * 4 + [WALK] + [STOP] * 4)
    assert not any(held)
    _, held = run(h, [STOP])
    assert held == [True]


def test_it_lets_go_one_tick_after_the_goal_moves_and_blends_back() -> None:
    """The first moving tick's plan was asked under the stop goal, so the hold keeps it; then the
    policy's action comes back over reentry_ticks."""
    h = hold(0.02, blend_ticks=1, reentry_ticks=3)
    actions, held = run(h, [STOP] * 3 + [WALK] * 6)
    assert held == [True] * 4 + [False] * 5
    np.testing.assert_allclose(actions[3], STAND)
    for k, weight in enumerate((0.25, 0.5, 0.75, 1.0, 1.0), start=4):
        np.testing.assert_allclose(actions[k], weight * POLICY + (1 - weight) * STAND)


def test_by_default_the_policys_own_action_comes_back_at_once() -> None:
    # A blend from the stand damped the four-gait policy's first steps into pronk (sim.stand_hold).
    h = hold(0.02, blend_ticks=1)
    actions, held = run(h, [STOP] * 3 + [WALK] * 3)
    assert held == [True] * 4 + [False] * 2
    for action in actions[4:]:
        np.testing.assert_allclose(action, POLICY)


def test_one_moving_tick_while_holding_does_not_let_go() -> None:
    h = hold(0.02)
    _, held = run(h, [STOP] * 3 + [WALK] + [STOP] * 3)
    assert all(held) and h.holds == 1


def test_reset_starts_a_new_episode() -> None:
    h = hold(0.1)
    run(h, [STOP] * 10)
    assert h.holding
    h.reset()
    _, held = run(h, [STOP] * 4)
    assert not any(held)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"after": -1.0},
        {"after": math.nan},
        {"after": math.inf},
        {"blend_ticks": 0},
        {"extra_damping": -0.1},
        {"reentry_ticks": -1},
    ],
)
def test_bad_settings_are_refused(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        StandHoldConfig(**{"after": 1.0, **kwargs})


def test_a_state_of_the_wrong_size_is_refused() -> None:
    with pytest.raises(ValueError, match="state"):
        hold(1.0).act(STOP, np.zeros(12), POLICY)


def test_robot_and_eval_settings_carry_it_and_refuse_bad_values(monkeypatch) -> None:
    from pydantic import ValidationError

    from robot_client.config import RobotSettings
    from sim.cli import EvalSettings

    monkeypatch.setenv("DIFFUSELOCO_STAND_AFTER", "1.5")
    assert RobotSettings().client_config().stand_after == 1.5
    monkeypatch.delenv("DIFFUSELOCO_STAND_AFTER")
    assert RobotSettings().client_config().stand_after == 1.0  # the robot's default: on
    assert EvalSettings(policy="expert:trot").stand_after == 0.0  # the evaluation: policy alone
    for bad in (-1.0, 61.0, math.nan):
        with pytest.raises(ValidationError, match="stand_after"):
            RobotSettings(stand_after=bad)
        with pytest.raises(ValidationError, match="stand_after"):
            EvalSettings(policy="expert:trot", stand_after=bad)
    assert EvalSettings(policy="expert:trot", stand_after=1.0).stand_after == 1.0
