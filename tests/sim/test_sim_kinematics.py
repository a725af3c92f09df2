from __future__ import annotations

import mujoco
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim.env import Go1Env
from sim.experts import kinematics as kin

HOME = np.array([0.0, 0.9, -1.8] * 4)
offsets = arrays(np.float64, (12,), elements=st.floats(-0.5, 0.5))


@given(offsets)
@settings(max_examples=200, deadline=None)
def test_ik_fk_round_trip(delta: np.ndarray) -> None:
    q = HOME + delta
    q[2::3] = np.clip(q[2::3], -2.7, -0.95)  # keep the knee bent (the IK's branch)
    back = kin.leg_ik(kin.foot_positions(q), clip=False).reshape(12)
    np.testing.assert_allclose(back, q, atol=1e-9)


def test_fk_matches_mujoco_foot_sites() -> None:
    env = Go1Env()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = HOME + rng.uniform(-0.4, 0.4, 12)
        env.data.qpos[7:] = q
        mujoco.mj_forward(env.model, env.data)
        np.testing.assert_allclose(env.truth().foot_pos_body, kin.foot_positions(q), atol=1e-9)


def test_jacobian_matches_finite_differences() -> None:
    q = (HOME + np.random.default_rng(1).uniform(-0.3, 0.3, 12)).reshape(4, 3)
    jac = kin.foot_jacobians(q)
    eps = 1e-6
    for j in range(3):
        dq = np.zeros((4, 3))
        dq[:, j] = eps
        numeric = (kin.foot_positions(q + dq) - kin.foot_positions(q - dq)) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, j], numeric, atol=1e-7)
