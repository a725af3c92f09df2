"""Which goals a robot obeys: in sequence order, and inside the active checkpoint's goal ranges.

Anyone who can publish on the robot's goal channel could otherwise send vx 3.0 to a checkpoint
trained for 0-0.8 m/s, or replay an old goal. The gate is pure bookkeeping (no Zenoh, thread-safe)
so the rules can be tested alone:

- a goal's `seq` must be above every seq seen before (a replayed or reordered goal is refused);
- every field must lie inside the protocol's sanity limits, and, once the robot knows the active
  checkpoint's `goal_ranges`, inside those;
- a goal that arrives before the ranges are known waits (`pending`) and is applied once they are,
  if it fits them;
- when the checkpoint changes, the goal in force is clamped into the new ranges.
"""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import replace

from protocol.checkpoint_metadata import CheckpointMetadataError, check_goal_ranges
from protocol.go1 import GOAL_SANITY_LIMITS
from protocol.messages import Goal

logger = logging.getLogger(__name__)

Ranges = dict[str, tuple[float, float]]


def parse_goal_ranges(metadata: object) -> Ranges | None:
    """`metadata["goal_ranges"]` as the checkpoint format checks it, or None when it is missing or bad."""
    raw = metadata.get("goal_ranges") if isinstance(metadata, dict) else None
    try:
        return check_goal_ranges(raw)
    except CheckpointMetadataError:
        return None


def out_of(goal: Goal, ranges: Ranges) -> list[str]:
    """The goal's fields outside `ranges`, each with its value and range."""
    return [
        f"{name}={getattr(goal, name)} not in [{lo}, {hi}]"
        for name, (lo, hi) in ranges.items()
        if not lo <= getattr(goal, name) <= hi
    ]


class GoalGate:
    """The goal in force for one robot, and the count of goals refused."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._goal: Goal | None = None
        self._pending: Goal | None = None
        self._last_seq: int | None = None
        self.ranges: Ranges | None = None
        self.ranges_for: str = ""  # the checkpoint id the ranges belong to
        self.rejected = 0

    def get(self) -> Goal | None:
        with self._lock:
            return self._goal

    def reject(self, reason: str) -> None:
        with self._lock:
            self.rejected += 1
        logger.warning("goal refused: %s", reason)

    def offer(self, goal: Goal) -> bool:
        """Apply `goal` (or hold it until the ranges are known). False, counted, if refused."""
        with self._lock:
            reason = self._check(goal)
            if reason is None:
                self._last_seq = goal.seq
                if self.ranges is None:
                    self._pending = goal
                else:
                    self._goal, self._pending = goal, None
                return True
        self.reject(reason)
        return False

    def _check(self, goal: Goal) -> str | None:
        if self._last_seq is not None and goal.seq <= self._last_seq:
            return f"seq {goal.seq} is not after {self._last_seq} (replayed or reordered)"
        values = [goal.vx, goal.yaw_rate, goal.height]
        if not all(math.isfinite(v) for v in values):
            return "non-finite field"
        bad = out_of(goal, GOAL_SANITY_LIMITS)
        if not bad and self.ranges is not None:
            bad = out_of(goal, self.ranges)
        return "; ".join(bad) if bad else None

    def set_ranges(self, checkpoint_id: str, ranges: Ranges) -> None:
        """The active checkpoint's ranges: apply a waiting goal that fits, clamp the one in force."""
        with self._lock:
            self.ranges, self.ranges_for = ranges, checkpoint_id
            pending, self._pending = self._pending, None
            if pending is not None and not out_of(pending, ranges):
                self._goal = pending
            elif pending is not None:
                self.rejected += 1
                logger.warning("held goal seq %d does not fit %s", pending.seq, checkpoint_id)
            if self._goal is not None and out_of(self._goal, ranges):
                clamped = {
                    name: min(max(getattr(self._goal, name), lo), hi)
                    for name, (lo, hi) in ranges.items()
                }
                self._goal = replace(self._goal, **clamped)
