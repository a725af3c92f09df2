"""`scripts/fault_walk.py`'s bookkeeping (the run itself is tests/integration's server-kill test
with the shipped checkpoint, and the script's own figures in the README)."""

from __future__ import annotations

from scripts.fault_walk import longest_fallback


def test_longest_fallback_counts_after_the_first_policy_tick() -> None:
    start = ["safe"] * 5  # the start-up SAFE before any plan is not a fallback
    modes = start + ["policy"] * 3 + ["plan_buffer"] * 2 + ["safe"] * 4 + ["policy", "safe"]
    assert longest_fallback(modes) == 6
    assert longest_fallback(start) == 0
    assert longest_fallback(["policy"] * 4) == 0
