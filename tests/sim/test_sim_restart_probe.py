"""scripts/restart_probe.py: what a trial did around its restart after a stop."""

from __future__ import annotations

import numpy as np

from scripts.restart_probe import WALK, restart_row, restart_schedule, summarize

DT = 0.02
# Each pair 9 ticks: the stride (18) is the only period in `stride_period`'s search range, which a
# perfect square wave would otherwise tie with its multiples.
PACE = [[True, False, True, False], [False, True, False, True]]  # FR+RR, then FL+RL
TROT = [[True, False, False, True], [False, True, True, False]]


def _trial(stop: float, before: list[list[bool]], tail_vx: float, fall_at: float | None):
    """A synthetic trial: `before` gait for WALK s, a stand with `tail_vx` of creep, then trot."""
    schedule = restart_schedule(stop, 0.5, 4.0)
    time = DT * np.arange(1, round(schedule.duration / DT) + 1)
    restart = WALK + stop
    contacts = np.ones((len(time), 4), dtype=bool)
    walking, after = time <= WALK, time > restart
    for mask, pattern in ((walking, before), (after, TROT)):
        ticks = np.flatnonzero(mask)
        contacts[ticks] = [pattern[(i // 9) % 2] for i in range(len(ticks))]
    vx = np.where(walking | after, 0.5, tail_vx)
    fallen = np.zeros(len(time), dtype=bool)
    if fall_at is not None:
        fallen[time >= fall_at] = True
    return time, vx, contacts, fallen


def test_a_restart_is_read_from_the_walk_before_and_after_it() -> None:
    row = restart_row(*_trial(2.0, PACE, -0.1, None), stop=2.0)
    assert row["gait_before"] == "pace" and row["gait_after"] == "trot"
    assert abs(row["stop_tail_abs_vx"] - 0.1) < 1e-9
    assert row["fell_after_restart_s"] is None and not row["fell_before_restart"]


def test_a_fall_is_timed_from_the_restart_and_one_in_the_stop_is_apart() -> None:
    after = restart_row(*_trial(2.0, PACE, 0.0, WALK + 2.0 + 0.7), stop=2.0)
    assert abs(after["fell_after_restart_s"] - 0.7) < DT and after["gait_after"] is None
    during = restart_row(*_trial(4.0, PACE, 0.0, WALK + 1.0), stop=4.0)
    assert during["fell_before_restart"] and during["fell_after_restart_s"] is None


def test_summary_counts_restarts_and_falls_by_the_gait_before() -> None:
    rows = [
        restart_row(*_trial(2.0, PACE, 0.12, WALK + 2.5), stop=2.0),
        restart_row(*_trial(2.0, PACE, 0.08, None), stop=2.0),
        restart_row(*_trial(2.0, TROT, 0.0, None), stop=2.0),
        restart_row(*_trial(2.0, TROT, 0.0, WALK + 1.0), stop=2.0),  # fell in the stop
    ]
    summary = summarize(rows)
    assert summary["restarts"] == {"pace": 2, "trot": 1}
    assert summary["falls_after_restart"] == {"pace": 1}
    assert summary["fell_before_restart"] == 1
    assert abs(summary["median_stop_tail_abs_vx"]["pace"] - 0.10) < 1e-9
