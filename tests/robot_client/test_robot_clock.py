"""Clocks: real-time pacing and deadlines from a fake clock; lockstep waits for the reply."""

from __future__ import annotations

import threading

import pytest

from robot_client.clock import LockstepClock, RealTimeClock
from robot_client.transport import Received, ReplyInbox


class FakeTime:
    def __init__(self) -> None:
        self.now = 100.0
        self.wall_step = 0.0  # an NTP step: moves the wall clock only
        self.slept: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def wall(self) -> float:
        return 1_700_000_000.0 + self.now + self.wall_step

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


def test_real_time_paces_ticks_and_sets_deadlines() -> None:
    ft = FakeTime()
    clock = RealTimeClock(
        0.02, realtime_factor=2.0, monotonic=ft.monotonic, wall=ft.wall, sleep=ft.sleep
    )
    clock.start()
    start_wall = ft.wall()
    assert clock.wait_for_tick(0) == 0.0
    ft.now += 0.004  # work during tick 0
    clock.wait_for_tick(1)
    assert ft.slept[-1] == pytest.approx(0.006)  # period 0.01 s at 2x
    assert clock.deadline(5) == pytest.approx(start_wall + 0.05)
    assert clock.query_timeout(4) == pytest.approx(0.05)


def test_real_time_deadlines_follow_a_wall_clock_step() -> None:
    # A robot that boots before NTP syncs: its wall clock jumps after start, its monotonic does not.
    ft = FakeTime()
    clock = RealTimeClock(0.02, monotonic=ft.monotonic, wall=ft.wall, sleep=ft.sleep)
    clock.start()
    before = clock.deadline(10)
    ft.wall_step = 3600.0
    assert clock.deadline(10) == pytest.approx(before + 3600.0)
    ft.now += 0.1  # time passing on both clocks leaves a tick's deadline where it was
    assert clock.deadline(10) == pytest.approx(before + 3600.0)


def test_real_time_counts_overruns_and_reanchors_after_a_stall() -> None:
    ft = FakeTime()
    clock = RealTimeClock(0.02, monotonic=ft.monotonic, wall=ft.wall, sleep=ft.sleep)
    clock.start()
    ft.now += 0.5  # a 25-period stall
    lag = clock.wait_for_tick(1)
    assert lag == pytest.approx(0.48)
    assert clock.overruns == 1
    # Re-anchored: tick 2 is one period after now, not a burst of catch-up ticks.
    ft.slept.clear()
    clock.wait_for_tick(2)
    assert ft.slept and ft.slept[0] == pytest.approx(0.02)


def test_lockstep_waits_for_the_reply_of_that_request() -> None:
    inbox = ReplyInbox()
    clock = LockstepClock(reply_timeout=2.0)
    threading.Timer(0.05, inbox.put, args=(Received(7, 0.0, error_code="x"),)).start()
    clock.wait_for_reply(inbox, 7)
    assert clock.timeouts == 0
    assert [i.request_seq for i in inbox.drain()] == [7]


def test_lockstep_stops_waiting_when_the_query_ends_without_answer() -> None:
    inbox = ReplyInbox()
    clock = LockstepClock(reply_timeout=0.05)
    threading.Timer(0.01, inbox.finish, args=(3,)).start()
    clock.wait_for_reply(inbox, 3)
    assert clock.timeouts == 0
    clock.wait_for_reply(inbox, 4)  # nothing ever comes
    assert clock.timeouts == 1
