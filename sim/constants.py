"""Unitree Go1 facts, data only (docs/architecture.md §3; Menagerie `unitree_go1`, BSD-3, and Unitree's URDF).

Imported `as consts`. Everything is in JOINT_NAMES order (FR, FL, RR, RL x hip, thigh, calf) and in SI
units: metres, kilograms, radians, newton-metres.
"""

from __future__ import annotations

from pathlib import Path

from protocol.spaces import JOINT_NAMES, JOINTS_PER_LEG, LEGS, NUM_JOINTS

__all__ = ["JOINT_NAMES", "JOINTS_PER_LEG", "LEGS", "NUM_JOINTS"]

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

# Default (home) pose per leg: hip, thigh, calf (rad); trunk height of the home keyframe (m).
HOME_LEG_POSE: tuple[float, float, float] = (0.0, 0.9, -1.8)
HOME_POSE: tuple[float, ...] = HOME_LEG_POSE * len(LEGS)
HOME_TRUNK_HEIGHT = 0.27

# Joint ranges per leg joint (rad).
JOINT_RANGE_HIP: tuple[float, float] = (-0.863, 0.863)  # abduction
JOINT_RANGE_THIGH: tuple[float, float] = (-0.686, 4.501)
JOINT_RANGE_CALF: tuple[float, float] = (-2.818, -0.888)
JOINT_RANGES: tuple[tuple[float, float], ...] = (
    JOINT_RANGE_HIP,
    JOINT_RANGE_THIGH,
    JOINT_RANGE_CALF,
) * len(LEGS)

# Torque limits (N·m).
TORQUE_LIMIT_HIP = 23.7
TORQUE_LIMIT_THIGH = 23.7
TORQUE_LIMIT_CALF = 35.55
TORQUE_LIMITS: tuple[float, ...] = (TORQUE_LIMIT_HIP, TORQUE_LIMIT_THIGH, TORQUE_LIMIT_CALF) * len(
    LEGS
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

# Nominal joint PD gains shared by every gait (per-episode randomization scales them ±20 %).
KP_NOMINAL = 60.0  # N·m/rad
KD_NOMINAL = 1.5  # N·m·s/rad

GRAVITY = 9.81  # m/s²
