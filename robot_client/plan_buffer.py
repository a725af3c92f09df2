"""Plans by start tick: which predicted action, if any, belongs to a given control tick.

A reply to the request for tick t0 carries a_{t0} .. a_{t0+n-1}: its plan covers ticks t0 .. t0+n-1,
and at tick t its action is row t - t0. At tick t the robot applies the row of the newest plan (largest
start tick <= t) that still covers t. A plan is therefore never applied to a tick it was not predicted
for, however late it arrives, and the start ticks of the plans applied never decrease: a reply older
than the plan already in use can never be picked again and is dropped as stale.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class Verdict(StrEnum):
    """What the buffer did with an offered plan."""

    ACCEPTED = "accepted"
    DUPLICATE = "duplicate"  # a reply for a sequence number already seen
    STALE = "stale"  # can never be applied: its window has passed, or a newer plan is in use


@dataclass(frozen=True, eq=False)
class Plan:
    """One reply's action sequence, addressed by the tick its first row is for."""

    seq: int
    start_tick: int  # t0: row 0 is a_{t0}
    actions: np.ndarray  # (n, ACTION_DIM) absolute joint targets, rad
    checkpoint_id: str = ""
    latency_ms: float = -1.0  # request sent -> reply received

    @property
    def horizon(self) -> int:
        return int(self.actions.shape[0])

    @property
    def last_tick(self) -> int:
        return self.start_tick + self.horizon - 1

    def covers(self, tick: int) -> bool:
        return self.start_tick <= tick <= self.last_tick

    def action_at(self, tick: int) -> np.ndarray:
        """a_tick from this plan; ValueError if the plan does not cover `tick`."""
        if not self.covers(tick):
            raise ValueError(
                f"plan seq {self.seq} covers ticks {self.start_tick}..{self.last_tick}. Got {tick}."
            )
        return self.actions[tick - self.start_tick]


@dataclass(frozen=True)
class Lookup:
    """The plan chosen for a tick and the row used."""

    plan: Plan
    index: int  # tick - plan.start_tick; 0 means the plan was made for this very tick

    @property
    def action(self) -> np.ndarray:
        return self.plan.actions[self.index]


@dataclass
class PlanBuffer:
    """Plans keyed by start tick, with duplicate and staleness checks. Single-threaded (the loop's)."""

    seen_capacity: int = 1024  # how many sequence numbers to remember for duplicate detection
    _plans: dict[int, Plan] = field(default_factory=dict)
    _seen: set[int] = field(default_factory=set)
    _seen_order: deque[int] = field(default_factory=deque)
    _in_use_start: int = -1  # start tick of the plan last returned by `lookup`

    def offer(self, plan: Plan, now_tick: int) -> Verdict:
        """Store `plan` if it can still be applied at `now_tick` or later."""
        if plan.seq in self._seen:
            return Verdict.DUPLICATE
        self._remember(plan.seq)
        if plan.last_tick < now_tick or plan.start_tick <= self._in_use_start:
            return Verdict.STALE
        current = self._plans.get(plan.start_tick)
        if current is not None and current.seq > plan.seq:
            return Verdict.STALE  # two requests for one tick: the later request wins
        self._plans[plan.start_tick] = plan
        return Verdict.ACCEPTED

    def lookup(self, tick: int) -> Lookup | None:
        """The newest plan covering `tick`, or None. Prunes plans that can no longer be used."""
        self._plans = {s: p for s, p in self._plans.items() if p.last_tick >= tick}
        starts = [s for s in self._plans if s <= tick]
        if not starts:
            return None
        start = max(starts)
        self._in_use_start = start
        plan = self._plans[start]
        return Lookup(plan, tick - start)

    def has_plan_for(self, start_tick: int) -> bool:
        return start_tick in self._plans

    def clear(self) -> None:
        """Forget every plan (a new episode); sequence numbers stay remembered."""
        self._plans.clear()
        self._in_use_start = -1

    def __len__(self) -> int:
        return len(self._plans)

    def _remember(self, seq: int) -> None:
        self._seen.add(seq)
        self._seen_order.append(seq)
        while len(self._seen_order) > self.seen_capacity:
            self._seen.discard(self._seen_order.popleft())
