"""The spaces every side agrees on: state, action and goal layouts, and the checkpoint signature.

These are source-agnostic (paper appendix "Details in Offline Locomotion Dataset"): the state is
proprioception only, with no base linear velocity, so that the same policy can run on a real Go1.
"""

from __future__ import annotations

import numpy as np

# Joint order everywhere (MuJoCo Menagerie Go1): FR, FL, RR, RL x (hip, thigh, calf).
LEGS: tuple[str, ...] = ("FR", "FL", "RR", "RL")
JOINTS_PER_LEG: tuple[str, ...] = ("hip", "thigh", "calf")
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS_PER_LEG)
NUM_JOINTS = len(JOINT_NAMES)  # 12

# State s: [q (12) rad, qd (12) rad/s, projected gravity in the base frame (3) unit, base angular
# velocity in the base frame (3) rad/s]. Projected gravity carries roll/pitch without absolute yaw.
STATE_LAYOUT: tuple[tuple[str, int], ...] = (
    ("joint_pos", NUM_JOINTS),
    ("joint_vel", NUM_JOINTS),
    ("projected_gravity", 3),
    ("base_ang_vel", 3),
)
STATE_DIM = sum(size for _, size in STATE_LAYOUT)  # 30


def state_slice(name: str) -> slice:
    """Where the field `name` of STATE_LAYOUT sits in a state vector."""
    start = 0
    for field, size in STATE_LAYOUT:
        if field == name:
            return slice(start, start + size)
        start += size
    raise ValueError(f"`name` must be one of {[f for f, _ in STATE_LAYOUT]}. Got {name!r}.")


# Action a: absolute joint-position PD targets in radians, in JOINT_NAMES order.
ACTION_DIM = NUM_JOINTS
ACTION_MODE = "absolute"

# Gaits a contact pattern is classified as (sim.evaluation.metrics.classify_gait), e.g. in telemetry.
GAIT_LABELS: tuple[str, ...] = ("stand", "trot", "pace", "bound", "pronk")

# Goal g: forward velocity (m/s, base frame), yaw rate (rad/s), base height (m).
GOAL_FIELDS: tuple[str, ...] = ("vx", "yaw_rate", "height")
GOAL_DIM = len(GOAL_FIELDS)


def is_stop_goal(goal):
    """A goal asking to stand still: vx and yaw rate both exactly zero. `goal` (..., 3); a bool, or
    a bool array over the leading axes. Experts stand on it, the collector writes it for stops, the
    trainer counts restarts from it and the transitions suite expects a stand during it."""

    g = np.asarray(goal)
    return (g[..., 0] == 0.0) & (g[..., 1] == 0.0)


# Paper defaults (hyperparameter table): history h, predicted actions n, DDPM steps K.
DEFAULT_HISTORY = 8
DEFAULT_HORIZON = 4
DEFAULT_DIFFUSION_STEPS = 10
CONTROL_DT = 0.02  # s, 50 Hz policy
SIM_DT = 0.002  # s, 500 Hz physics and PD law

# Checkpoint (ONNX) signature. Inputs are raw (unnormalized) histories; the graph normalizes.
#   state_history  (B, h, STATE_DIM)   s_k for k = t-h .. t-1
#   action_history (B, h, ACTION_DIM)  a_{k-1}, the action applied before s_k was measured
#   goal_history   (B, h, GOAL_DIM)    g_k
#   noise          (B, S, n, ACTION_DIM) standard normal; noise[:, 0] is the initial sample and
#                  noise[:, j] (j >= 1) the variance noise added by denoising step j. S is the
#                  number of sampling steps (1 for a non-diffusion baseline, which ignores it).
# Output:
#   actions        (B, n, ACTION_DIM)  raw joint targets a_t .. a_{t+n-1}
ONNX_INPUTS: tuple[str, ...] = ("state_history", "action_history", "goal_history", "noise")
ONNX_OUTPUTS: tuple[str, ...] = ("actions",)
# Key in the ONNX model's metadata_props holding the checkpoint's JSON metadata.
ONNX_METADATA_KEY = "diffuseloco"
# That JSON document's keys and checks: protocol.checkpoint_metadata.CheckpointMetadata.
