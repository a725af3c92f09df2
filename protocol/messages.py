"""Message dataclasses: what travels on each channel. Encoding lives in `protocol.codec`.

Arrays are float32 numpy arrays with the shapes noted; scalars are plain Python values. Times are
Unix seconds (float) on the sender's clock; durations are milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, ClassVar

import numpy as np

from protocol.spaces import NUM_JOINTS
from protocol.version import PROTOCOL_VERSION


class RobotMode(StrEnum):
    """What the robot is executing: a fresh plan, a later action of an older plan, a damped stand
    because no plan covers the tick (SAFE), or the stand it holds itself under a lasting stop goal
    (STAND, the optional stand hold: sim.stand_hold)."""

    POLICY = "policy"
    PLAN_BUFFER = "plan_buffer"
    SAFE = "safe"
    STAND = "stand"


@dataclass(eq=False)
class InferenceRequest:
    """Robot -> server, sent right after measuring s_{t-1}: asks for a_t .. a_{t+n-1}.

    The request is self-contained (the robot owns its history), so any server replica can answer.
    """

    KIND: ClassVar[str] = "infer_request"
    robot_id: str
    seq: int  # strictly increasing per robot
    tick: int  # t, the tick whose action the reply's first row is for
    sent_at: float  # s, robot clock
    deadline: float  # s, robot clock; after it the answer is useless
    states: np.ndarray  # (h, STATE_DIM) s_k, k = t-h .. t-1
    actions: np.ndarray  # (h, ACTION_DIM) a_{k-1}, applied before s_k was measured
    goals: np.ndarray  # (h, GOAL_DIM) g_k
    version: int = PROTOCOL_VERSION


@dataclass(eq=False)
class InferenceReply:
    """Server -> robot: the action sequence a_t .. a_{t+n-1} for the request `seq`."""

    KIND: ClassVar[str] = "infer_reply"
    robot_id: str
    seq: int
    tick: int
    actions: np.ndarray  # (n, ACTION_DIM) absolute joint targets, rad
    checkpoint_id: str
    server_id: str
    queue_ms: float
    infer_ms: float
    batch_size: int
    version: int = PROTOCOL_VERSION


@dataclass
class ErrorReply:
    """Server -> robot: why a request got no actions. `code` is an `ErrorCode` value."""

    KIND: ClassVar[str] = "error_reply"
    code: str
    message: str
    server_id: str
    robot_id: str | None = None
    seq: int | None = None
    version: int = PROTOCOL_VERSION


@dataclass
class Goal:
    """Control surface -> robot: the commanded goal."""

    KIND: ClassVar[str] = "goal"
    robot_id: str
    vx: float  # m/s, base frame
    yaw_rate: float  # rad/s
    height: float  # m
    seq: int = 0
    issued_at: float = 0.0
    version: int = PROTOCOL_VERSION

    def as_array(self) -> np.ndarray:
        return np.array([self.vx, self.yaw_rate, self.height], dtype=np.float32)


@dataclass(eq=False)
class RobotState:
    """Robot -> anyone, every tick: proprioception, the action applied after it, and the goal."""

    KIND: ClassVar[str] = "robot_state"
    robot_id: str
    episode: int  # increases on every reset, so a recorder can split episodes
    tick: int
    time: float
    state: np.ndarray  # (STATE_DIM,) s_t
    action: np.ndarray  # (ACTION_DIM,) a_t, applied right after measuring s_t
    goal: np.ndarray  # (GOAL_DIM,) g_t
    version: int = PROTOCOL_VERSION


@dataclass(eq=False)
class Telemetry:
    """Robot -> anyone, every tick: evaluation truth and the health of the control loop."""

    KIND: ClassVar[str] = "telemetry"
    robot_id: str
    tick: int
    time: float
    base_lin_vel: np.ndarray  # (3,) m/s, base frame, from the simulator (or an estimator)
    base_ang_vel: np.ndarray  # (3,) rad/s, base frame
    goal: np.ndarray  # (GOAL_DIM,)
    contacts: list[bool]  # FR, FL, RR, RL
    mode: str  # RobotMode value
    latency_ms: float  # last round trip, -1 when none yet
    deadline_misses: int
    mode_changes: dict[str, int] = field(default_factory=dict)  # entries into each mode
    checkpoint_id: str = ""
    fallen: bool = False
    # For drawing the robot (optional: a sender without them reads as the origin pose, joints at 0).
    base_pos: np.ndarray = field(default_factory=lambda: np.zeros(3, np.float32))  # (3,) world, m
    base_quat: np.ndarray = field(  # (4,) wxyz, world_from_body
        default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0], np.float32)
    )
    joint_pos: np.ndarray = field(  # (NUM_JOINTS,) rad, JOINT_NAMES order
        default_factory=lambda: np.zeros(NUM_JOINTS, np.float32)
    )
    gait: str = ""  # GAIT_LABELS value over the last second of contacts; "" when not known
    version: int = PROTOCOL_VERSION


@dataclass
class CheckpointInfo:
    """A checkpoint as the registry lists it."""

    KIND: ClassVar[str] = "checkpoint_info"
    name: str
    checkpoint_id: str  # content hash prefix, tags every reply it produced
    size_bytes: int
    metadata: dict[str, Any]
    active: bool = False
    version: int = PROTOCOL_VERSION


MESSAGE_TYPES: tuple[type, ...] = (
    InferenceRequest,
    InferenceReply,
    ErrorReply,
    Goal,
    RobotState,
    Telemetry,
    CheckpointInfo,
)
