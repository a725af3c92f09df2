"""Stand hold: the robot holds its stand pose itself once a stop goal has lasted a while.

The stop goal is the robot's goal from the moment it starts until someone sets one, and after every
stop. The data's stops last 1-3 s including the braking and never come first, and the shipped DDPMs
do not all hold a stand for longer (docs/results.md, "Standing still"): a policy that keeps sampling plans
for a robot that should stand still can drift or shuffle until it falls. The hold takes that job
off the policy the way SAFE does when plans stop coming: after `after` seconds of an unbroken stop
goal the joint targets move from the measured pose to the stand pose with extra damping
(`StandPose.targets`, which SAFE uses too) and stay there.

The robot keeps sending its history while it holds, so the policy's history shows the stand it is
in; when a moving goal arrives the hold lets go one tick later (the plan applied then is the first
one asked for under the moving goal: the delayed-input timing) and applies the policy's actions
from that tick on, as leaving SAFE at start-up does. A restart is then a walk off from a settled
stand. Blending the hold's last target into the first actions instead (`reentry_ticks` > 0, as
leaving SAFE after a lost link did until SAFE's exit was measured the same way) made the
four-gait policy restart in pronk in 49 of 60 restarts with 5 blended ticks, against 5 of 60
unblended (scripts/restart_probe.py, results/eval/stand_hold/restarts/); its first plans from a
held stand are near pace or trot in 79 % of draws (results/eval/stand_hold/held_start_census.py),
so the blend, not the still stand, made those restarts pronk.

Off unless asked (`after` 0) here and in `diffuseloco eval`: every evaluation in docs/results.md
is without it unless it says so. The robot client turns it on by default
(RobotClientConfig.stand_after).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from protocol import go1
from protocol.spaces import CONTROL_DT, NUM_JOINTS, STATE_DIM, is_stop_goal, state_slice

_JOINT_POS = state_slice("joint_pos")
_JOINT_VEL = state_slice("joint_vel")


@dataclass(frozen=True)
class StandHoldConfig:
    """When the robot takes the stand over and how it moves there. `after` 0: never."""

    after: float = 0.0  # s of unbroken stop goal before the robot holds the stand; 0 = off
    blend_ticks: int = 25  # ticks from the measured pose to the stand pose (0.5 s at 50 Hz)
    extra_damping: float = 1.0  # N·m·s/rad added to the PD damping while holding
    reentry_ticks: int = 0  # ticks to blend from the hold's target to the policy's on release

    def __post_init__(self) -> None:
        if not (math.isfinite(self.after) and self.after >= 0.0):
            raise ValueError(f"`after` must be finite and >= 0 (0: off). Got {self.after}.")
        if self.blend_ticks < 1:
            raise ValueError(f"`blend_ticks` must be >= 1. Got {self.blend_ticks}.")
        if not (math.isfinite(self.extra_damping) and self.extra_damping >= 0.0):
            raise ValueError(f"`extra_damping` must be finite and >= 0. Got {self.extra_damping}.")
        if self.reentry_ticks < 0:
            raise ValueError(f"`reentry_ticks` must be >= 0. Got {self.reentry_ticks}.")


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """(low, high) joint ranges (12,) from the robot's facts (protocol.go1)."""
    ranges = np.asarray(go1.JOINT_RANGES, dtype=np.float64)  # (12, 2)
    if ranges.shape != (NUM_JOINTS, 2):
        raise ValueError(f"joint ranges must be ({NUM_JOINTS}, 2). Got {ranges.shape}.")
    return ranges[:, 0], ranges[:, 1]


@dataclass(frozen=True, eq=False)
class StandPose:
    """Where a fallback stands the robot: the stand pose, the PD stiffness that folds extra
    damping into targets, and the joint ranges the targets stay in. SAFE and the stand hold
    both move the robot here."""

    pose: np.ndarray  # (12,) rad
    kp: float  # N·m/rad
    joint_low: np.ndarray  # (12,) rad
    joint_high: np.ndarray  # (12,) rad

    def __post_init__(self) -> None:
        if not self.kp > 0.0:
            raise ValueError(f"`kp` must be > 0. Got {self.kp}.")
        for name in ("pose", "joint_low", "joint_high"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (NUM_JOINTS,):
                raise ValueError(f"`{name}` must have shape ({NUM_JOINTS},). Got {value.shape}.")
            object.__setattr__(self, name, value.copy())

    @classmethod
    def go1(cls, kp: float) -> StandPose:
        """The Go1's home pose and joint ranges (protocol.go1) at stiffness `kp`."""
        low, high = joint_limits()
        return cls(np.asarray(go1.HOME_POSE, dtype=np.float64), float(kp), low, high)

    def targets(
        self,
        entry_pose: np.ndarray,
        ticks: int,
        blend_ticks: int,
        joint_vel: np.ndarray,
        extra_damping: float,
    ) -> np.ndarray:
        """Joint targets (12,) `ticks` ticks (>= 1) into a move from `entry_pose` to the stand
        pose over `blend_ticks`, with `extra_damping` folded in and clipped to the joint ranges."""
        beta = min(1.0, ticks / blend_ticks)
        entry_pose = np.asarray(entry_pose, dtype=np.float64)
        pose = entry_pose + beta * (self.pose - entry_pose)
        # Extra damping as a target offset: kp·(a − q) − kd·q̇ with a = pose − (c/kp)·q̇ adds −c·q̇.
        damped = pose - (extra_damping / self.kp) * np.asarray(joint_vel, dtype=np.float64)
        return np.clip(damped, self.joint_low, self.joint_high)


def reentry_weight(step: int, reentry_ticks: int) -> float:
    """Weight of the policy's action `step` ticks (>= 1) after a fallback let go: rises linearly
    and reaches 1 one tick after the last blended one."""
    return min(1.0, step / (reentry_ticks + 1))


class StandHold:
    """One robot's stand hold: call `act` once per tick with the goal in force and the policy's
    action; it returns the action to apply and whether the hold produced it."""

    def __init__(
        self, config: StandHoldConfig, stand: StandPose, control_dt: float = CONTROL_DT
    ) -> None:
        self.config = config
        self.stand = stand
        self.control_dt = control_dt
        self.holds = 0  # times the hold took a stand over, since construction
        self.reset()

    @property
    def enabled(self) -> bool:
        return self.config.after > 0.0

    def reset(self) -> None:
        """A new episode: no stop goal yet, not holding."""
        self.holding = False
        self._stop_ticks = 0  # ticks of unbroken stop goal so far
        self._moving_ticks = 0  # ticks of a moving goal while holding
        self._ticks = 0
        self._entry_pose = self.stand.pose.copy()
        self._last_target = self.stand.pose.copy()
        self._reentry_step: int | None = None

    def act(
        self, goal: np.ndarray, state: np.ndarray, policy_action: np.ndarray
    ) -> tuple[np.ndarray, bool]:
        """(action to apply, True when it is the hold's) for this tick, given the goal in force,
        the measured state (STATE_DIM,) and the action the policy's plan gives this tick."""
        policy_action = np.asarray(policy_action, dtype=np.float64)
        if not self.enabled:
            return policy_action, False
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (STATE_DIM,):
            raise ValueError(f"`state` must have shape ({STATE_DIM},). Got {state.shape}.")
        stop = bool(is_stop_goal(np.asarray(goal)))
        self._stop_ticks = self._stop_ticks + 1 if stop else 0
        if self.holding:
            self._moving_ticks = 0 if stop else self._moving_ticks + 1
            # Let go on the second moving tick: the first one's plan was asked under the stop goal.
            if self._moving_ticks >= 2:
                self.holding = False
                self._reentry_step = 0
        elif stop and self._stop_ticks * self.control_dt >= self.config.after - 1e-9:
            self.holding = True
            self.holds += 1
            self._moving_ticks = 0
            self._ticks = 0
            self._reentry_step = None
            self._entry_pose = state[_JOINT_POS].copy()
        if self.holding:
            self._ticks += 1
            self._last_target = self.stand.targets(
                self._entry_pose,
                self._ticks,
                self.config.blend_ticks,
                state[_JOINT_VEL],
                self.config.extra_damping,
            )
            return self._last_target.copy(), True
        if self._reentry_step is not None:
            self._reentry_step += 1
            alpha = reentry_weight(self._reentry_step, self.config.reentry_ticks)
            if alpha < 1.0:
                return alpha * policy_action + (1.0 - alpha) * self._last_target, False
            self._reentry_step = None
        return policy_action, False
