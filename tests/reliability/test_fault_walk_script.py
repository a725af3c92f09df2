"""`scripts/fault_walk.py`'s bookkeeping (the run itself is tests/integration's server-kill test
with the shipped checkpoint, and the script's own figures in the README)."""

from __future__ import annotations

import numpy as np

from scripts.fault_walk import (
    fall_ticks,
    gaits_around_fallback,
    longest_fallback,
    longest_fallback_run,
)


def test_longest_fallback_counts_after_the_first_policy_tick() -> None:
    start = ["safe"] * 5  # the start-up SAFE before any plan is not a fallback
    modes = start + ["policy"] * 3 + ["plan_buffer"] * 2 + ["safe"] * 4 + ["policy", "safe"]
    assert longest_fallback(modes) == 6
    assert longest_fallback(start) == 0
    assert longest_fallback(["policy"] * 4) == 0


def _gait_contacts(pattern: list[list[bool]], ticks: int) -> np.ndarray:
    return np.array([pattern[i % len(pattern)] for i in range(ticks)], dtype=bool)


# FR FL RR RL, 10-tick phases: trot pairs the diagonals, pace the sides.
TROT = [[True, False, False, True]] * 10 + [[False, True, True, False]] * 10
PACE = [[True, False, True, False]] * 10 + [[False, True, False, True]] * 10


def test_gaits_around_fallback_reads_each_side_after_its_settle() -> None:
    modes = ["safe"] * 10 + ["policy"] * 200 + ["safe"] * 50 + ["policy"] * 200
    contacts = np.concatenate(
        [
            np.ones((10, 4), dtype=bool),
            _gait_contacts(TROT, 200),
            np.ones((50, 4), dtype=bool),
            _gait_contacts(PACE, 200),
        ]
    )
    assert gaits_around_fallback(modes, contacts, longest_fallback_run(modes), settle_ticks=40) == (
        "trot",
        "pace",
    )
    # Never back in POLICY after the fallback: no gait after it.
    assert gaits_around_fallback(
        modes[:260], contacts[:260], longest_fallback_run(modes[:260]), settle_ticks=40
    ) == ("trot", None)
    # A settle longer than the walk after the fallback reads nothing there.
    assert gaits_around_fallback(
        modes, contacts, longest_fallback_run(modes), settle_ticks=300
    ) == (None, None)
    assert gaits_around_fallback(["safe"] * 5, np.ones((5, 4), dtype=bool), None) == (None, None)


def test_a_late_plan_before_the_outage_does_not_split_the_walk() -> None:
    modes = ["safe"] * 10 + ["policy"] * 30 + ["plan_buffer"] + ["policy"] * 169 + ["safe"] * 50
    modes += ["policy"] * 200
    contacts = np.concatenate(
        [
            np.ones((10, 4), dtype=bool),
            _gait_contacts(TROT, 200),
            np.ones((50, 4), dtype=bool),
            _gait_contacts(PACE, 200),
        ]
    )
    assert longest_fallback_run(modes) == (210, 260)
    assert gaits_around_fallback(modes, contacts, longest_fallback_run(modes), settle_ticks=40) == (
        "trot",
        "pace",
    )


def test_fall_ticks_are_the_last_ticks_of_episodes_that_ended() -> None:
    from types import SimpleNamespace

    episodes = [0] * 5 + [1] * 3 + [2] * 4
    records = [SimpleNamespace(index=i, episode=e) for i, e in enumerate(episodes)]
    assert fall_ticks(records) == [4, 7]
    assert fall_ticks(records[:5]) == [] and fall_ticks([]) == []
