"""Clocks: when each tick starts and how long the loop waits for a reply. The loop is the same for both.

    RealTimeClock   tick k starts at t0 + k·dt / realtime_factor on the wall clock; the loop never waits
                    for a reply: whatever plan is in the buffer when the tick starts is what it has.
    LockstepClock   ticks start as soon as the loop gets to them; at each tick the loop waits for the
                    answer to the request for that tick (up to `reply_timeout`), so a run is
                    deterministic whenever the server is.

Deadlines on the wire are Unix seconds (the server compares them with its own clock).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol


class ReplyWaiter(Protocol):
    def wait_for(self, request_seq: int, timeout: float) -> bool: ...


class Clock(Protocol):
    """What the loop asks of a clock."""

    overruns: int  # ticks that started more than one period late (real time only)

    def start(self) -> None: ...

    def wait_for_tick(self, index: int) -> float:
        """Block until tick `index` (counted from `start`) may begin; returns how late it began, s."""
        ...

    def deadline(self, index: int) -> float:
        """Unix time by which the plan for tick `index` must have arrived."""
        ...

    def query_timeout(self, horizon: int) -> float:
        """How long a query may stay open, s: past this its plan cannot be used any more."""
        ...

    def wait_for_reply(self, inbox: ReplyWaiter, request_seq: int | None) -> None:
        """Called at each tick before the plan buffer is read."""
        ...


class RealTimeClock:
    """Wall-clock pacing at `realtime_factor` × real time (2.0 runs twice as fast)."""

    def __init__(
        self,
        control_dt: float,
        realtime_factor: float = 1.0,
        max_lag_periods: float = 5.0,
        monotonic: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not control_dt > 0.0:
            raise ValueError(f"`control_dt` must be > 0. Got {control_dt}.")
        if not realtime_factor > 0.0:
            raise ValueError(f"`realtime_factor` must be > 0. Got {realtime_factor}.")
        self.period = control_dt / realtime_factor  # s of wall time per tick
        self.max_lag_periods = max_lag_periods
        self._monotonic, self._wall, self._sleep = monotonic, wall, sleep
        self._t0_mono = 0.0
        self.overruns = 0

    def start(self) -> None:
        self._t0_mono = self._monotonic()

    def wait_for_tick(self, index: int) -> float:
        target = self._t0_mono + index * self.period
        now = self._monotonic()
        if now < target:
            self._sleep(target - now)
            now = self._monotonic()
        lag = max(0.0, now - target)
        if lag > self.period:
            self.overruns += 1
        if lag > self.max_lag_periods * self.period:
            # Far behind (a stall): re-anchor instead of bursting through the missed ticks.
            self._t0_mono += lag
        return lag

    def deadline(self, index: int) -> float:
        # The wall clock is read now, not once at start: an NTP step after start (a robot that
        # boots unsynced) would otherwise leave every later deadline in the old time frame.
        return self._wall() + (self._t0_mono + index * self.period - self._monotonic())

    def query_timeout(self, horizon: int) -> float:
        return max(0.05, (horizon + 1) * self.period)

    def wait_for_reply(self, inbox: ReplyWaiter, request_seq: int | None) -> None:
        return None


class LockstepClock:
    """The simulation waits for every reply (up to `reply_timeout` s of wall time)."""

    def __init__(self, reply_timeout: float = 5.0, wall: Callable[[], float] = time.time) -> None:
        if not reply_timeout > 0.0:
            raise ValueError(f"`reply_timeout` must be > 0. Got {reply_timeout}.")
        self.reply_timeout = reply_timeout
        self._wall = wall
        self.overruns = 0
        self.timeouts = 0

    def start(self) -> None:
        return None

    def wait_for_tick(self, index: int) -> float:
        return 0.0

    def deadline(self, index: int) -> float:
        return self._wall() + self.reply_timeout

    def query_timeout(self, horizon: int) -> float:
        return self.reply_timeout

    def wait_for_reply(self, inbox: ReplyWaiter, request_seq: int | None) -> None:
        if request_seq is not None and not inbox.wait_for(request_seq, self.reply_timeout):
            self.timeouts += 1
