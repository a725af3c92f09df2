"""Unitree Go1 simulator facts, data only (docs/architecture.md §3; Menagerie `unitree_go1`, BSD-3, and Unitree's URDF).

Imported `as consts`. Everything is in JOINT_NAMES order (FR, FL, RR, RL x hip, thigh, calf) and in SI
units: metres, kilograms, radians, newton-metres.
"""

from __future__ import annotations

from pathlib import Path

from protocol.go1 import (
    HOME_LEG_POSE,
    HOME_POSE,
    HOME_TRUNK_HEIGHT,
    JOINT_RANGE_CALF,
    JOINT_RANGE_HIP,
    JOINT_RANGE_THIGH,
    JOINT_RANGES,
    KD_NOMINAL,
    KP_NOMINAL,
    TORQUE_LIMIT_CALF,
    TORQUE_LIMIT_HIP,
    TORQUE_LIMIT_THIGH,
    TORQUE_LIMITS,
)
from protocol.spaces import JOINT_NAMES, JOINTS_PER_LEG, LEGS, NUM_JOINTS

# The robot's pose, limits and gains live in protocol.go1 (shared with the trainer, server and
# robot); re-exported so the simulator reads every Go1 fact from `consts`.
__all__ = [
    "HOME_LEG_POSE",
    "HOME_POSE",
    "HOME_TRUNK_HEIGHT",
    "JOINT_NAMES",
    "JOINT_RANGES",
    "JOINT_RANGE_CALF",
    "JOINT_RANGE_HIP",
    "JOINT_RANGE_THIGH",
    "JOINTS_PER_LEG",
    "KD_NOMINAL",
    "KP_NOMINAL",
    "LEGS",
    "NUM_JOINTS",
    "TORQUE_LIMITS",
    "TORQUE_LIMIT_CALF",
    "TORQUE_LIMIT_HIP",
    "TORQUE_LIMIT_THIGH",
]

MODEL_XML: Path = Path(__file__).parent / "assets" / "go1.xml"

# MJCF names (looked up by name, never by index).
TRUNK_BODY = "trunk"
FLOOR_GEOM = "floor"
IMU_SITE = "imu"
JOINT_MJCF_NAMES: tuple[str, ...] = tuple(f"{name}_joint" for name in JOINT_NAMES)
ACTUATOR_NAMES: tuple[str, ...] = JOINT_NAMES
FOOT_SITES: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEGS)
FOOT_GEOMS: tuple[str, ...] = tuple(f"{leg}_foot" for leg in LEGS)
# Bodies whose touching the floor counts as a fall.
FALL_BODIES: tuple[str, ...] = (TRUNK_BODY,) + tuple(
    f"{leg}_{part}" for leg in LEGS for part in ("hip", "thigh")
)

# Kinematics (m). Hip joint positions in the trunk frame, per leg (x, y).
HIP_OFFSETS: dict[str, tuple[float, float]] = {
    "FR": (0.1881, -0.04675),
    "FL": (0.1881, 0.04675),
    "RR": (-0.1881, -0.04675),
    "RL": (-0.1881, 0.04675),
}
# +1 for left legs, -1 for right legs (sign of the thigh's y offset).
LEG_SIDE: dict[str, int] = {"FR": -1, "FL": 1, "RR": -1, "RL": 1}
THIGH_Y_OFFSET = 0.08  # hip joint -> thigh joint along y, signed by LEG_SIDE
THIGH_LENGTH = 0.213
CALF_LENGTH = 0.213
FOOT_RADIUS = 0.023
FOOT_FRICTION = 0.8

# Masses (kg): trunk and one leg's links; total ~12.74 kg.
TRUNK_MASS = 5.204
HIP_MASS = 0.68
THIGH_MASS = 1.009
CALF_MASS = 0.195862
TOTAL_MASS = TRUNK_MASS + len(LEGS) * (HIP_MASS + THIGH_MASS + CALF_MASS)

GRAVITY = 9.81  # m/s²
