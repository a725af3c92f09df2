"""The joint PD law and the target interpolation the robot applies between 50 Hz actions.

The robot's only actuation input is a 12-vector of absolute joint targets per control tick. Across the
physics substeps of a tick the target moves linearly from the previous tick's action to the new one,
so a recorded action sequence alone reproduces the motion. Experts fold any torque or velocity
feed-forward into that action with `fold_feedforward`.
"""

from __future__ import annotations

import numpy as np


def pd_torque(
    q: np.ndarray,
    qd: np.ndarray,
    q_target: np.ndarray,
    kp: float | np.ndarray,
    kd: float | np.ndarray,
    torque_limit: float | np.ndarray,
) -> np.ndarray:
    """Joint torques (N·m) = clip(kp·(q_target − q) − kd·qd, ±torque_limit)."""
    tau = kp * (q_target - q) - kd * qd
    return np.clip(tau, -torque_limit, torque_limit)


def interpolated_targets(previous: np.ndarray, action: np.ndarray, substeps: int) -> np.ndarray:
    """Targets for each substep (substeps, 12): linear from `previous` (excluded) to `action`."""
    alphas = np.arange(1, substeps + 1, dtype=np.float64)[:, None] / substeps  # (S, 1)
    return previous[None, :] + alphas * (action - previous)[None, :]


def fold_feedforward(
    q_des: np.ndarray,
    qd_des: np.ndarray,
    tau_ff: np.ndarray,
    kp: float | np.ndarray,
    kd: float | np.ndarray,
) -> np.ndarray:
    """The position target that makes kp·(a − q) − kd·qd equal kp·(q_des − q) + kd·(qd_des − qd) + τ_ff.

    a = q_des + (τ_ff + kd·qd_des) / kp, computed with the nominal gains.
    """
    return q_des + (tau_ff + kd * qd_des) / kp
