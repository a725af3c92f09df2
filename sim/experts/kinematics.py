"""Analytic 3-DOF leg kinematics of the Go1, vectorized over the four legs (FR, FL, RR, RL).

Foot positions are in the trunk frame relative to the trunk origin and match MuJoCo's foot sites.
Each leg: abduction about x at the hip offset, then the thigh joint (about y) `THIGH_Y_OFFSET` to the
side, then the calf joint `THIGH_LENGTH` down the thigh, the foot `CALF_LENGTH` down the calf.
"""

from __future__ import annotations

import numpy as np

from sim import constants as consts

HIP_POS: np.ndarray = np.array([[*consts.HIP_OFFSETS[leg], 0.0] for leg in consts.LEGS])  # (4, 3)
SIDE: np.ndarray = np.array([consts.LEG_SIDE[leg] for leg in consts.LEGS], dtype=np.float64)  # (4,)
L0 = consts.THIGH_Y_OFFSET
L1 = consts.THIGH_LENGTH
L2 = consts.CALF_LENGTH
_LOWER = np.array([r[0] for r in consts.JOINT_RANGES]).reshape(4, 3)
_UPPER = np.array([r[1] for r in consts.JOINT_RANGES]).reshape(4, 3)


def foot_positions(q: np.ndarray) -> np.ndarray:
    """Forward kinematics: joint angles (12,) or (4, 3) -> foot positions (4, 3) in the trunk frame."""
    q = np.asarray(q, dtype=np.float64).reshape(4, 3)
    q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2]
    x = -L1 * np.sin(q2) - L2 * np.sin(q2 + q3)
    z = -L1 * np.cos(q2) - L2 * np.cos(q2 + q3)
    y = SIDE * L0
    c1, s1 = np.cos(q1), np.sin(q1)
    return HIP_POS + np.stack([x, y * c1 - z * s1, y * s1 + z * c1], axis=1)


def foot_jacobians(q: np.ndarray) -> np.ndarray:
    """d(foot position)/d(leg joints): (4, 3, 3), row = xyz, column = hip, thigh, calf."""
    q = np.asarray(q, dtype=np.float64).reshape(4, 3)
    q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2]
    s2, c2 = np.sin(q2), np.cos(q2)
    s23, c23 = np.sin(q2 + q3), np.cos(q2 + q3)
    x = -L1 * s2 - L2 * s23
    z = -L1 * c2 - L2 * c23
    y = SIDE * L0
    c1, s1 = np.cos(q1), np.sin(q1)
    jac = np.zeros((4, 3, 3))
    jac[:, 1, 0] = -y * s1 - z * c1
    jac[:, 2, 0] = y * c1 - z * s1
    # d(x, 0, z)/dq2 = (z, 0, -x); d(x, 0, z)/dq3 = (-L2 c23, 0, L2 s23); then rotate about x by q1.
    for col, (a, b) in ((1, (z, -x)), (2, (-L2 * c23, L2 * s23))):
        jac[:, 0, col] = a
        jac[:, 1, col] = -b * s1
        jac[:, 2, col] = b * c1
    return jac


def leg_ik(feet: np.ndarray, clip: bool = True) -> np.ndarray:
    """Inverse kinematics: foot positions (4, 3) in the trunk frame -> joint angles (4, 3).

    Knee-backward solution (calf angle negative). Unreachable targets are pulled onto the workspace
    boundary; with `clip` the result is clipped to the joint ranges.
    """
    rel = np.asarray(feet, dtype=np.float64).reshape(4, 3) - HIP_POS
    px, py, pz = rel[:, 0], rel[:, 1], rel[:, 2]
    y = SIDE * L0
    r_yz_sq = np.maximum(py**2 + pz**2 - L0**2, 1e-9)
    z = -np.sqrt(r_yz_sq)  # leg length projected in its sagittal plane (below the hip)
    q1 = np.arctan2(pz, py) - np.arctan2(z, y)
    q1 = (q1 + np.pi) % (2.0 * np.pi) - np.pi
    length_sq = px**2 + z**2
    cos_knee = np.clip((length_sq - L1**2 - L2**2) / (2.0 * L1 * L2), -1.0, 1.0)
    q3 = -np.arccos(cos_knee)
    phi = np.arctan2(-px, -z)
    q2 = phi - np.arctan2(L2 * np.sin(q3), L1 + L2 * np.cos(q3))
    q = np.stack([q1, q2, q3], axis=1)
    if clip:
        q = np.clip(q, _LOWER, _UPPER)
    return q
