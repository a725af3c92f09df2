"""Mode machine: POLICY -> PLAN_BUFFER (up to n-1 ticks) -> SAFE -> POLICY with a smooth re-entry."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.messages import RobotMode
from robot_client.modes import ModeMachine, SafetyConfig
from robot_client.plan_buffer import Plan, PlanBuffer
from sim.env import STAND_ACTION
from sim.stand_hold import StandPose, joint_limits

STAND = np.asarray(STAND_ACTION, dtype=np.float64)
ZERO = np.zeros(12)


def machine(**kwargs) -> ModeMachine:
    low, high = joint_limits()
    m = ModeMachine(SafetyConfig(**kwargs), StandPose(STAND, 60.0, low, high))
    m.reset(STAND)
    return m


def plan(seq: int, start: int, offset: float = 0.1, n: int = 4) -> Plan:
    return Plan(seq, start, np.tile(STAND + offset, (n, 1)).astype(np.float32))


def test_fallback_sequence_and_recovery() -> None:
    m, buf = machine(reentry_ticks=3), PlanBuffer()
    modes = []
    for t in range(0, 16):
        # Replies arrive for ticks 1-3 and from tick 11 on; 4-10 are lost.
        if t >= 1 and not 4 <= t <= 10:
            buf.offer(plan(t, t), now_tick=t)
        d = m.decide(buf.lookup(t), STAND, ZERO)
        modes.append(d.mode)
    P, B, S = RobotMode.POLICY, RobotMode.PLAN_BUFFER, RobotMode.SAFE
    assert modes == [S, P, P, P, B, B, B, S, S, S, S, P, P, P, P, P]
    # Start-up SAFE is not a change; then policy, plan buffer, safe, policy again.
    assert m.mode_changes == {"policy": 2, "plan_buffer": 1, "safe": 1}


def test_plan_buffer_rows_match_the_tick() -> None:
    m, buf = machine(), PlanBuffer()
    buf.offer(plan(1, 1), now_tick=1)
    for t in (1, 2, 3, 4):
        d = m.decide(buf.lookup(t), STAND, ZERO)
        assert d.plan_tick + d.plan_index == t


def test_safe_moves_from_entry_pose_to_stand_with_extra_damping() -> None:
    m = machine(stand_blend_ticks=4, extra_damping=1.2)
    entry = STAND + 0.2
    buf = PlanBuffer()
    buf.offer(plan(1, 1), now_tick=1)
    m.decide(buf.lookup(1), STAND, ZERO)  # POLICY
    actions = [m.decide(None, entry, ZERO).action for _ in range(6)]
    np.testing.assert_allclose(actions[0], entry + 0.25 * (STAND - entry))
    np.testing.assert_allclose(actions[3], STAND)
    np.testing.assert_allclose(actions[5], STAND)
    qd = np.full(12, 2.0)
    damped = m.decide(None, entry, qd).action
    np.testing.assert_allclose(damped, STAND - 1.2 / 60.0 * qd)  # kp(a-q) - kd qd adds -1.2 qd


def test_reentry_blends_from_the_last_safe_action() -> None:
    m, buf = machine(reentry_ticks=3), PlanBuffer()
    buf.offer(plan(1, 1, offset=0.0), now_tick=1)
    m.decide(buf.lookup(1), STAND, ZERO)
    for _ in range(5):
        m.decide(None, STAND, ZERO)  # SAFE holds the stand
    buf.offer(plan(7, 7, offset=0.4), now_tick=7)
    blends, actions = [], []
    for t in range(7, 11):
        d = m.decide(buf.lookup(t), STAND, ZERO)
        blends.append(d.blend)
        actions.append(d.action)
    assert blends == pytest.approx([0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(actions[0], STAND + 0.25 * 0.4)
    np.testing.assert_allclose(actions[3], STAND + 0.4, rtol=1e-6)


def test_by_default_the_first_fresh_plan_after_safe_is_applied_as_it_is() -> None:
    m, buf = machine(), PlanBuffer()
    buf.offer(plan(1, 1, offset=0.0), now_tick=1)
    m.decide(buf.lookup(1), STAND, ZERO)
    for _ in range(5):
        m.decide(None, STAND + 0.1, ZERO)  # SAFE, entered away from the stand pose
    buf.offer(plan(7, 7, offset=0.4), now_tick=7)
    d = m.decide(buf.lookup(7), STAND, ZERO)
    assert d.mode is RobotMode.POLICY and d.blend == 1.0
    np.testing.assert_allclose(d.action, STAND + 0.4, rtol=1e-6)


def test_startup_exit_is_not_blended() -> None:
    m, buf = machine(reentry_ticks=5), PlanBuffer()
    buf.offer(plan(1, 1, offset=0.3), now_tick=1)
    m.decide(None, STAND, ZERO)  # tick 0: start-up SAFE
    d = m.decide(buf.lookup(1), STAND, ZERO)
    assert d.mode is RobotMode.POLICY and d.blend == 1.0


def test_safe_is_left_only_for_a_fresh_plan() -> None:
    m, buf = machine(), PlanBuffer()
    m.decide(None, STAND, ZERO)
    buf.offer(plan(1, 1), now_tick=2)  # late: covers tick 2 at row 1
    assert m.decide(buf.lookup(2), STAND, ZERO).mode is RobotMode.SAFE


def test_config_errors_name_the_field() -> None:
    with pytest.raises(ValueError, match="stand_blend_ticks"):
        SafetyConfig(stand_blend_ticks=0)
    with pytest.raises(ValueError, match="extra_damping"):
        SafetyConfig(extra_damping=-1.0)
