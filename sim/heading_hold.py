"""Heading hold: the robot-side outer loop that makes a policy's mean yaw rate the goal's.

The experts that wrote the data steer on their heading error from the simulator's true yaw
(sim.experts.controller). A policy sees only 0.16-0.32 s of proprioception, so a steady yaw-rate
bias (on soft ground the shipped policies turn at ~0.38 rad/s for 0.3 asked) is invisible to it:
the heading error that the experts correct is the integral of that bias. The robot can measure
it: the world-frame yaw rate is the gyro projected on the up direction, which projected gravity
gives, and its integral against the goal's yaw rate is the heading error. The hold adds
`gain` × (that error beyond a dead band) to the yaw-rate goal the policy is conditioned on (the
"heading command" of legged_gym-style velocity policies), which drives the mean yaw rate to the
goal's: at a steady state the error is constant, so the yaw rate's mean is the goal's.

The hold is a slow loop for a steady bias; disturbances are the policy's to ride out:
- a dead band keeps the goal still within a stride: the trunk's yaw rate swings by ±0.4 rad/s in a
  pace, so the heading error swings by a few hundredths of a radian each stride, and a goal that
  follows it jitters from tick to tick, which the data never showed;
- it starts integrating only `settle_time` after a reset (an episode's start, a stop), once the gait
  is under way, and its correction changes at most `max_correction_rate`: a start-up stumble that
  yaws the trunk 0.2 rad in 0.2 s otherwise has the policy asked to turn mid-recovery.
Versions without these parts saw go1_walk fall early in forward_0.7 trials (3 of 30, then 1 of 50);
whether the hold or the policy's own start caused them was not separated (docs/results.md, heading hold).

The goal a user sets stays the goal that is recorded and scored; only the policy's input changes.
A stop goal resets the hold (a standing robot must not be asked to turn back).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.spaces import CONTROL_DT, STATE_DIM, is_stop_goal, state_slice

_GRAVITY = state_slice("projected_gravity")
_GYRO = state_slice("base_ang_vel")


@dataclass(frozen=True)
class HeadingHoldConfig:
    """Gains of the hold. `gain` 0 turns it off (the policy gets the goal as set)."""

    gain: float = 1.0  # rad/s of yaw-rate goal per rad of heading error beyond the dead band
    dead_band: float = 0.1  # rad of heading error that changes nothing
    max_error: float = 0.5  # rad; beyond it the heading reference follows the robot (no wind-up)
    max_correction: float = 0.15  # rad/s, largest change to the yaw-rate goal
    max_correction_rate: float = 0.1  # rad/s per s, fastest change of that correction
    settle_time: float = 2.0  # s after a reset before the hold integrates

    def __post_init__(self) -> None:
        for name in (
            "gain",
            "dead_band",
            "max_error",
            "max_correction",
            "max_correction_rate",
            "settle_time",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"`{name}` must be finite and >= 0. Got {value}.")


def world_yaw_rate(state: np.ndarray) -> float:
    """Yaw rate about the world's vertical (rad/s) from one state: the base-frame gyro projected
    on the up direction, which is minus the unit projected gravity."""
    state = np.asarray(state, dtype=np.float64)
    if state.shape != (STATE_DIM,):
        raise ValueError(f"`state` must have shape ({STATE_DIM},). Got {state.shape}.")
    gravity = state[_GRAVITY]
    norm = float(np.linalg.norm(gravity))
    if not norm > 0.0:
        return float(state[_GYRO][2])
    return float(-np.dot(gravity / norm, state[_GYRO]))


class HeadingHold:
    """One robot's heading error and the yaw-rate goal it asks of the policy."""

    def __init__(
        self,
        config: HeadingHoldConfig | None = None,
        control_dt: float = CONTROL_DT,
        yaw_rate_range: tuple[float, float] | None = None,
    ) -> None:
        self.config = config or HeadingHoldConfig()
        self.control_dt = control_dt
        # The checkpoint's yaw-rate range: the corrected goal never leaves what it was trained on.
        self.yaw_rate_range = yaw_rate_range
        self.error = 0.0  # rad, heading the robot still owes the goal (+ = turn more to the left)
        self.correction = 0.0  # rad/s added to the goal's yaw rate
        self._since_reset = 0.0  # s

    def reset(self) -> None:
        self.error = 0.0
        self.correction = 0.0
        self._since_reset = 0.0

    def policy_goal(self, state: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The goal to condition the policy on at this tick, given its state and the user's goal.
        Integrates (goal yaw rate − measured yaw rate) over one control period."""
        goal = np.asarray(goal, dtype=np.float64)
        cfg = self.config
        if cfg.gain == 0.0 or bool(is_stop_goal(goal)):
            self.reset()
            return goal.copy()
        self._since_reset += self.control_dt
        if self._since_reset <= cfg.settle_time:
            return goal.copy()
        self.error += (float(goal[1]) - world_yaw_rate(state)) * self.control_dt
        self.error = float(np.clip(self.error, -cfg.max_error, cfg.max_error))
        beyond = np.sign(self.error) * max(abs(self.error) - cfg.dead_band, 0.0)
        target = float(np.clip(cfg.gain * beyond, -cfg.max_correction, cfg.max_correction))
        step = cfg.max_correction_rate * self.control_dt
        self.correction += float(np.clip(target - self.correction, -step, step))
        out = goal.copy()
        out[1] = goal[1] + self.correction
        if self.yaw_rate_range is not None:
            out[1] = float(np.clip(out[1], *self.yaw_rate_range))
        return out
