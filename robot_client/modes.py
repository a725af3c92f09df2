"""The mode machine: fresh plan (POLICY), a later row of an older plan (PLAN_BUFFER), or a damped stand (SAFE).

    POLICY       the newest plan was made for this tick (row 0)
    PLAN_BUFFER  no fresh plan: the matching later row of the last plan (up to n-1 ticks)
    SAFE         no plan covers this tick: joint targets move from the pose measured on entry to the
                 stand pose, with extra damping folded into the targets

SAFE is left only for a fresh plan (row 0); re-entry can blend from the last safe action to the
policy's over `reentry_ticks` (default 0: the plan's own action, as the stand hold hands back; a
5-tick blend made the four-gait policy pronk after 22 of 30 recoveries, docs/results.md,
"Reliability"). An episode starts in SAFE
(no plan can exist for tick 0): that start-up SAFE is not counted as a mode change, and leaving it is
not blended, so lockstep evaluation applies the policy's actions unchanged from tick 1 on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.messages import RobotMode
from robot_client.plan_buffer import Lookup
from sim.stand_hold import StandPose, reentry_weight


@dataclass(frozen=True)
class SafetyConfig:
    """How the robot falls back and recovers."""

    # Ticks from the entry pose to the stand pose (0.2 s at 50 Hz). Short, because the legs must
    # plant before the body outruns them: killed under go1_walk at 0.7 m/s, the robot fell in SAFE
    # in 1 of 20 trials with 10, 5 of 20 with 25 (the former default), 4 and 7 of 10 with 50 and 100
    # (results/eval/fault_reentry/).
    stand_blend_ticks: int = 10
    extra_damping: float = 1.0  # N·m·s/rad added to the PD damping in SAFE (folded into targets)
    # Ticks to blend from the safe action to the policy's after recovery. 0: the stand pose mixed
    # into the first actions moves all four legs alike, and the policy's history then continues
    # that: after server kills go1_multiskill pronked in 22 of 30 recoveries with 5 ticks and 2 of
    # 30 with 0, with the same 2 falls (both in SAFE); go1_walk trotted after all 18 either way.
    reentry_ticks: int = 0

    def __post_init__(self) -> None:
        if self.stand_blend_ticks < 1:
            raise ValueError(f"`stand_blend_ticks` must be >= 1. Got {self.stand_blend_ticks}.")
        if self.extra_damping < 0.0:
            raise ValueError(f"`extra_damping` must be >= 0. Got {self.extra_damping}.")
        if self.reentry_ticks < 0:
            raise ValueError(f"`reentry_ticks` must be >= 0. Got {self.reentry_ticks}.")


@dataclass(frozen=True)
class Decision:
    """The action for one tick and where it came from."""

    mode: RobotMode
    action: np.ndarray  # (12,) applied joint targets, rad
    plan_seq: int  # -1 in SAFE
    plan_tick: int  # start tick of the plan used, -1 in SAFE
    plan_index: int  # row of that plan, -1 in SAFE
    blend: float  # weight of the plan's action in `action` (1 outside re-entry, 0 in SAFE)
    plan_action: np.ndarray | None  # the plan's row before blending, None in SAFE


class ModeMachine:
    """Turns the plan-buffer lookup of each tick into an action and a mode, and counts mode changes."""

    def __init__(self, config: SafetyConfig, stand: StandPose) -> None:
        self.config = config
        self.stand = stand
        # The modes this machine picks; STAND is the stand hold's (robot_client.loop counts it).
        self.mode_changes: dict[str, int] = {
            m.value: 0 for m in (RobotMode.POLICY, RobotMode.PLAN_BUFFER, RobotMode.SAFE)
        }
        self.mode = RobotMode.SAFE
        self._startup = True
        self._safe_ticks = 0
        self._entry_pose = self.stand.pose.copy()
        self._last_action = self.stand.pose.copy()
        self._reentry_from: np.ndarray | None = None
        self._reentry_step = 0

    @property
    def total_mode_changes(self) -> int:
        return sum(self.mode_changes.values())

    def reset(self, joint_pos: np.ndarray) -> None:
        """A new episode: start-up SAFE from the measured pose; counters keep running."""
        self.mode = RobotMode.SAFE
        self._startup = True
        self._safe_ticks = 0
        self._entry_pose = np.asarray(joint_pos, dtype=np.float64).copy()
        self._last_action = self._entry_pose.copy()
        self._reentry_from = None

    def decide(
        self, lookup: Lookup | None, joint_pos: np.ndarray, joint_vel: np.ndarray
    ) -> Decision:
        """The action for this tick given the plan-buffer lookup and the measured joints (12,)."""
        if lookup is None or (lookup.index > 0 and self.mode is RobotMode.SAFE):
            self._switch(RobotMode.SAFE, joint_pos)
            decision = Decision(RobotMode.SAFE, self._safe_action(joint_vel), -1, -1, -1, 0.0, None)
        else:
            mode = RobotMode.POLICY if lookup.index == 0 else RobotMode.PLAN_BUFFER
            self._switch(mode, joint_pos)
            plan_action = np.asarray(lookup.action, dtype=np.float64)
            action, blend = self._blended(plan_action)
            decision = Decision(
                mode,
                action,
                lookup.plan.seq,
                lookup.plan.start_tick,
                lookup.index,
                blend,
                plan_action,
            )
        self._last_action = decision.action
        return decision

    # ----------------------------------------------------------------- internals
    def _switch(self, target: RobotMode, joint_pos: np.ndarray) -> None:
        if target is self.mode:
            return
        was_safe = self.mode is RobotMode.SAFE
        if target is RobotMode.SAFE:
            self._safe_ticks = 0
            self._entry_pose = np.asarray(joint_pos, dtype=np.float64).copy()
        elif was_safe and not self._startup and self.config.reentry_ticks > 0:
            self._reentry_from = self._last_action.copy()
            self._reentry_step = 0
        self._startup = False
        self.mode = target
        self.mode_changes[target.value] += 1

    def _safe_action(self, joint_vel: np.ndarray) -> np.ndarray:
        self._reentry_from = None
        self._safe_ticks += 1
        return self.stand.targets(
            self._entry_pose,
            self._safe_ticks,
            self.config.stand_blend_ticks,
            joint_vel,
            self.config.extra_damping,
        )

    def _blended(self, plan_action: np.ndarray) -> tuple[np.ndarray, float]:
        if self._reentry_from is None:
            return plan_action.copy(), 1.0
        self._reentry_step += 1
        alpha = reentry_weight(self._reentry_step, self.config.reentry_ticks)
        action = alpha * plan_action + (1.0 - alpha) * self._reentry_from
        if self._reentry_step >= self.config.reentry_ticks:
            self._reentry_from = None
        return action, alpha
