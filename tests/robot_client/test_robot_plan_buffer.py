"""Plan buffer: a plan is applied only to ticks it covers, at the matching row; stale and duplicate
replies are dropped; the plans applied never go back in time."""

from __future__ import annotations

import numpy as np

from robot_client.plan_buffer import Plan, PlanBuffer, Verdict


def make_plan(seq: int, start: int, n: int = 4) -> Plan:
    # Row i of the plan starting at `start` holds start*100 + i in every joint.
    rows = np.array([[start * 100 + i] * 12 for i in range(n)], dtype=np.float32)
    return Plan(seq=seq, start_tick=start, actions=rows)


def test_late_reply_is_used_at_its_matching_row_never_at_another_tick() -> None:
    buf = PlanBuffer()
    assert buf.offer(make_plan(seq=5, start=5), now_tick=7) is Verdict.ACCEPTED  # 2 ticks late
    found = buf.lookup(7)
    assert found is not None and found.index == 2
    assert found.action[0] == 502  # a_7 as predicted by the plan for tick 5
    assert buf.lookup(8).action[0] == 503
    assert buf.lookup(9) is None  # the plan covered 5..8 only


def test_reply_whose_window_has_passed_is_stale() -> None:
    buf = PlanBuffer()
    assert buf.offer(make_plan(seq=1, start=1), now_tick=5) is Verdict.STALE
    assert buf.lookup(5) is None


def test_duplicate_seq_is_dropped() -> None:
    buf = PlanBuffer()
    assert buf.offer(make_plan(seq=3, start=3), now_tick=3) is Verdict.ACCEPTED
    assert buf.offer(make_plan(seq=3, start=3), now_tick=3) is Verdict.DUPLICATE


def test_reply_older_than_the_plan_in_use_is_stale() -> None:
    buf = PlanBuffer()
    buf.offer(make_plan(seq=6, start=6), now_tick=6)
    assert buf.lookup(6).plan.seq == 6
    # The request for tick 5 answers late: it still covers 6..8 but is older than the plan in use.
    assert buf.offer(make_plan(seq=5, start=5), now_tick=6) is Verdict.STALE
    assert buf.lookup(7).plan.seq == 6


def test_newest_covering_plan_wins_and_future_plans_wait() -> None:
    buf = PlanBuffer()
    buf.offer(make_plan(seq=1, start=1), now_tick=1)
    buf.offer(make_plan(seq=3, start=3), now_tick=1)  # arrived early: must not be used at tick 1-2
    assert buf.lookup(1).action[0] == 100
    assert buf.lookup(2).action[0] == 101
    assert buf.lookup(3).action[0] == 300


def test_clear_forgets_plans_but_remembers_seqs() -> None:
    buf = PlanBuffer()
    buf.offer(make_plan(seq=1, start=1), now_tick=1)
    buf.clear()
    assert buf.lookup(1) is None
    assert buf.offer(make_plan(seq=1, start=1), now_tick=0) is Verdict.DUPLICATE


def test_random_arrivals_never_apply_a_row_to_the_wrong_tick_or_go_back_in_time() -> None:
    rng = np.random.default_rng(0)
    buf = PlanBuffer()
    arrivals: dict[int, list[Plan]] = {}
    for start in range(1, 400):
        if rng.random() < 0.2:
            continue  # lost
        delay = int(rng.choice([0, 0, 0, 1, 2, 5]))  # ticks after its deadline
        arrivals.setdefault(start + delay, []).append(make_plan(seq=start, start=start))
        if rng.random() < 0.05:
            arrivals.setdefault(start + delay + 1, []).append(make_plan(seq=start, start=start))
    last_start = -1
    for tick in range(0, 410):
        for plan in arrivals.get(tick, []):
            buf.offer(plan, now_tick=tick)
        found = buf.lookup(tick)
        if found is None:
            continue
        assert found.plan.start_tick + found.index == tick
        assert found.action[0] == found.plan.start_tick * 100 + found.index
        assert found.plan.start_tick >= last_start
        last_start = found.plan.start_tick
