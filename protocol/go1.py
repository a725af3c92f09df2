"""Unitree Go1 facts and defaults shared by every package, data only (docs/architecture.md §3).

The one home of the pose, PD gains, joint and torque limits, heights and goal limits: the simulator
(`sim.constants` re-exports these next to its MJCF names), the trainer's exporter, the server's
checkpoint validation, the wire codec and the robot's safety layer all read them from here. Imported
`as go1`. JOINT_NAMES order (FR, FL, RR, RL x hip, thigh, calf); SI units (m, rad, N·m, m/s, rad/s).
"""

from __future__ import annotations

from protocol.spaces import LEGS

# Default (home) pose per leg: hip, thigh, calf (rad); trunk height of the home keyframe (m).
HOME_LEG_POSE: tuple[float, float, float] = (0.0, 0.9, -1.8)
HOME_POSE: tuple[float, ...] = HOME_LEG_POSE * len(LEGS)
HOME_TRUNK_HEIGHT = 0.27  # m; also the commanded stand height (DEFAULT_GOAL)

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

# Nominal joint PD gains shared by every gait (per-episode randomization scales them ±20 %).
KP_NOMINAL = 60.0  # N·m/rad
KD_NOMINAL = 1.5  # N·m·s/rad
NOMINAL_PD_GAINS: dict[str, float] = {"kp": KP_NOMINAL, "kd": KD_NOMINAL}  # as datasets record them

# Stand-in-place goal (m/s, rad/s, m): used until the first goal arrives, written for stops.
DEFAULT_GOAL: dict[str, float] = {"vx": 0.0, "yaw_rate": 0.0, "height": HOME_TRUNK_HEIGHT}

# Hard limits on any goal on the wire (the codec refuses goals outside them); a checkpoint's own,
# narrower goal ranges live in its metadata and are enforced by the control surface and the robot.
GOAL_SANITY_LIMITS: dict[str, tuple[float, float]] = {
    "vx": (-3.0, 3.0),
    "yaw_rate": (-3.0, 3.0),
    "height": (0.10, 0.50),
}

# Goal ranges for a checkpoint whose dataset recorded none (untrained test and bench checkpoints);
# trained ones carry their experts' union (sim.experts.GOAL_RANGES).
FALLBACK_GOAL_RANGES: dict[str, tuple[float, float]] = {
    "vx": (0.0, 0.8),
    "yaw_rate": (-0.5, 0.5),
    "height": (0.22, 0.30),
}
