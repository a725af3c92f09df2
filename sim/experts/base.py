"""What every expert controller provides: a name, a stable goal range, and `act` on the true state."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.env import TrueState


@dataclass(frozen=True)
class GoalRange:
    """Closed ranges (lo, hi) of the goal fields inside which an expert is stable."""

    vx: tuple[float, float]  # m/s
    yaw_rate: tuple[float, float]  # rad/s
    height: tuple[float, float] = (0.25, 0.30)  # m

    def __post_init__(self) -> None:
        for name in ("vx", "yaw_rate", "height"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"`{name}` must be (lo, hi) with lo <= hi. Got {(lo, hi)}.")

    def as_dict(self) -> dict[str, list[float]]:
        return {"vx": list(self.vx), "yaw_rate": list(self.yaw_rate), "height": list(self.height)}

    def contains(self, goal: np.ndarray) -> bool:
        lows = (self.vx[0], self.yaw_rate[0], self.height[0])
        highs = (self.vx[1], self.yaw_rate[1], self.height[1])
        return all(lo - 1e-9 <= g <= hi + 1e-9 for g, lo, hi in zip(goal, lows, highs, strict=True))

    def union(self, other: GoalRange) -> GoalRange:
        def span(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
            return (min(a[0], b[0]), max(a[1], b[1]))

        return GoalRange(
            span(self.vx, other.vx),
            span(self.yaw_rate, other.yaw_rate),
            span(self.height, other.height),
        )


class Expert(Protocol):
    """A controller that turns (true state, goal) into the 12-vector action for `Go1Env.step`."""

    name: str
    goal_range: GoalRange

    def reset(self, truth: TrueState) -> None:
        """Start an episode from the settled stance described by `truth`."""
        ...

    def take_over(self, truth: TrueState, in_stride: bool = True) -> None:
        """Continue from the motion described by `truth` (a handover from another controller
        mid-stride): at the robot's speed and, with `in_stride`, in the stride its feet are in."""
        ...

    def act(self, truth: TrueState, goal: np.ndarray) -> np.ndarray:
        """Goal (vx m/s, yaw_rate rad/s, height m) -> absolute joint targets (12,) for the next tick."""
        ...
