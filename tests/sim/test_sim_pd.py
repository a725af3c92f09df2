from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sim.pd import fold_feedforward, interpolated_targets, pd_torque


def test_pd_law_and_clip() -> None:
    q = np.array([0.0, 1.0])
    qd = np.array([1.0, 0.0])
    tau = pd_torque(q, qd, np.array([0.1, 0.0]), 60.0, 1.5, 23.7)
    np.testing.assert_allclose(tau, [60 * 0.1 - 1.5, -23.7])


@given(
    st.floats(-2, 2), st.floats(-20, 20), st.floats(-2, 2), st.floats(-20, 20), st.floats(-10, 10)
)
def test_folded_target_equals_feedforward_pd(q, qd, q_des, qd_des, tau_ff) -> None:
    kp, kd = 60.0, 1.5
    a = fold_feedforward(np.array([q_des]), np.array([qd_des]), np.array([tau_ff]), kp, kd)
    folded = kp * (a - q) - kd * qd
    direct = kp * (q_des - q) + kd * (qd_des - qd) + tau_ff
    np.testing.assert_allclose(folded, direct, rtol=1e-9, atol=1e-9)


def test_interpolation_ends_at_action() -> None:
    prev, act = np.zeros(12), np.ones(12)
    t = interpolated_targets(prev, act, 10)
    assert t.shape == (10, 12)
    np.testing.assert_allclose(t[0], 0.1)
    np.testing.assert_allclose(t[-1], act)
