"""The transitions suite: goal schedules, per-segment metrics and gait-switch counts."""

from __future__ import annotations

import numpy as np
import pytest

from sim.evaluation.rollout import Trial
from sim.evaluation.suites import SCHEDULES, STOP_GOAL, SUITES, GoalSchedule
from sim.evaluation.transitions import gait_switches, segment_metrics
from sim.randomization import Dynamics

TROT = np.array([[1, 0, 0, 1], [0, 1, 1, 0]], dtype=bool)  # FR+RL, then FL+RR
PACE = np.array([[1, 0, 1, 0], [0, 1, 0, 1]], dtype=bool)  # FR+RR, then FL+RL


def _pattern(pair: np.ndarray, ticks: int, half: int = 10) -> np.ndarray:
    rows = [pair[(k // half) % 2] for k in range(ticks)]
    return np.array(rows)


def _trial(schedule: GoalSchedule, contacts: np.ndarray, vx: np.ndarray) -> Trial:
    n = len(contacts)
    time = 0.02 * np.arange(1, n + 1)
    goal = np.stack([schedule.goal_at(t - 0.02) for t in time])
    return Trial(
        time=time,
        goal=goal,
        vx=vx,
        yaw_rate=np.zeros(n),
        contacts=contacts,
        fallen=np.zeros(n, dtype=bool),
        torque=np.zeros((n, 12)),
        distance=1.0,
        dynamics=Dynamics(),
    )


def test_schedule_goals_and_boundaries() -> None:
    s = GoalSchedule("s", ((2.0, (0.5, 0.0, 0.27)), (1.0, (0.0, 0.0, 0.27))))
    assert s.duration == 3.0 and s.boundaries() == [(0.0, 2.0), (2.0, 3.0)]
    assert s.goal_at(1.99)[0] == 0.5 and s.goal_at(2.0)[0] == 0.0 and s.goal_at(9.0)[0] == 0.0
    names = [g.name for g in SCHEDULES["transitions"]]
    assert names == ["stop_and_go_0.5", "forward_turn_forward", "slow_fast_slow"]
    with pytest.raises(ValueError, match="segments"):
        GoalSchedule("bad", ((0.0, (0.5, 0.0, 0.27)),))


def test_the_stands_suite_holds_stands_longer_than_the_data_stops() -> None:
    stand, stop4, stop8 = SCHEDULES["stands"]
    assert stand.name == "stand_20" and stand.duration == 20.0
    assert all(goal[:2] == (0.0, 0.0) for _, goal in stand.segments)
    # The data's stops last 1-3 s (sim.collect.CollectConfig.stop_time); these last 4 and 8.
    assert [d for d, g in stop4.segments if g[0] == 0.0] == [4.0, 4.0]
    assert [d for d, g in stop8.segments if g[0] == 0.0] == [8.0, 8.0]


def test_the_goal_changes_suite_changes_the_goal_every_few_seconds() -> None:
    turns, joystick = SCHEDULES["goal_changes"]
    assert (turns.name, turns.duration, joystick.name, joystick.duration) == (
        "turns_between_straights",
        24.0,
        "joystick_3s",
        30.0,
    )
    yaw = [goal[1] for _, goal in turns.segments]
    assert yaw == [0.3, 0.0, -0.3, 0.0, 0.3, 0.0]  # a straight after every turn, both ways
    paper_goals = {g.goal for g in SUITES["paper"]}
    assert {goal for _, goal in joystick.segments} == paper_goals | {STOP_GOAL}
    assert all(d == 3.0 for d, _ in joystick.segments)


def test_trot_stop_pace_counts_one_switch() -> None:
    s = GoalSchedule(
        "trot_stop_pace",
        ((5.0, (0.5, 0.0, 0.27)), (2.0, (0.0, 0.0, 0.27)), (5.0, (0.5, 0.0, 0.27))),
    )
    contacts = np.concatenate(
        [_pattern(TROT, 250), np.ones((100, 4), dtype=bool), _pattern(PACE, 250)]
    )
    vx = np.concatenate([np.full(250, 0.45), np.zeros(100), np.full(250, 0.55)])
    seg = segment_metrics(_trial(s, contacts, vx), s)
    assert [x["gait"] for x in seg] == ["trot", "stand", "pace"]
    assert seg[0]["ev_pct"] == pytest.approx(10.0) and seg[1]["ev_pct"] is None
    assert seg[1]["stop"] and seg[1]["mean_vx"] == 0.0
    assert gait_switches(seg) == {"between_segments": 1, "inside_segments": 0}


def test_a_switch_inside_a_segment_is_counted() -> None:
    s = GoalSchedule("one", ((10.0, (0.5, 0.0, 0.27)),))
    contacts = np.concatenate([_pattern(TROT, 250), _pattern(PACE, 250)])
    seg = segment_metrics(_trial(s, contacts, np.full(500, 0.5)), s)
    assert gait_switches(seg)["inside_segments"] >= 1


def test_eval_cli_runs_transitions_on_another_description(tmp_path) -> None:
    """`eval --suite transitions --model MJCF` end to end with an expert: the trot expert stands at
    every stop, walks the other segments in trot, and never falls."""
    import json

    from diffuseloco_cli.main import main
    from sim import constants as consts

    variant = consts.MODEL_XML.parent / "go1_variant_damped_soft.xml"
    out = tmp_path / "t.json"
    argv = ["eval", "--policy", "expert:trot", "--suite", "transitions", "--trials", "1"]
    argv += ["--model", str(variant), "--json", str(out), "--plots", str(tmp_path / "plots")]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["model"] == str(variant) and data["suite"] == "transitions"
    assert data["stand_after"] == 0.0 and data["stand_hold"] is None
    stop_and_go = data["results"][0]
    assert stop_and_go["stability_pct"] == 100.0
    gaits = [s["gaits"] for s in stop_and_go["segments"]]
    assert gaits[1] == {"stand": 1} and gaits[0] == {"trot": 1}
    assert (tmp_path / "plots" / "stop_and_go_0.5_0_contacts.png").is_file()


def test_the_pace_expert_stands_through_every_stand_and_walks_on() -> None:
    """The stands suite end to end with an expert, which holds a stand as long as it is told."""
    from sim.evaluation.transitions import evaluate_schedules, markdown_table

    results = evaluate_schedules("expert:pace", SCHEDULES["stands"], trials=1, seed=0)
    assert [r["stability_pct"] for r in results] == [100.0, 100.0, 100.0]
    assert markdown_table("expert:pace", results, "stands").startswith(
        "policy `expert:pace`, suite `stands`"
    )
    for r in results:
        for seg in r["per_trial"][0]["segments"]:
            if seg["stop"]:
                assert seg["gait"] == "stand" and abs(seg["mean_vx"]) < 0.01
            else:
                assert seg["gait"] == "pace"


def test_a_segment_cut_by_a_fall_is_no_gait_switch() -> None:
    # Trot through the first segment, then stumble (bound-like contacts) and fall 3 s into the
    # second: the fall is reported as a fall, not as a switch to another gait.
    from sim.evaluation.transitions import _aggregate

    s = GoalSchedule("f_t_f", ((5.0, (0.4, 0.0, 0.27)), (5.0, (0.3, 0.3, 0.27))))
    bound = np.array([[1, 1, 0, 0], [0, 0, 1, 1]], dtype=bool)
    contacts = np.concatenate([_pattern(TROT, 250), _pattern(bound, 150)])
    trial = _trial(s, contacts, np.full(400, 0.4))
    trial.fallen[-1] = True
    seg = segment_metrics(trial, s)
    assert [x["completed"] for x in seg] == [True, False]
    assert seg[1]["gait"] == "bound"  # kept in the trial's record (the plot shades it)
    assert gait_switches(seg) == {"between_segments": 0, "inside_segments": 0}
    agg = _aggregate(
        s, [{"fell": True, "duration_s": 8.0, "segments": seg, "switches": gait_switches(seg)}]
    )
    assert agg["trials_with_a_switch"] == 0
    assert agg["segments"][0]["gaits"] == {"trot": 1} and agg["segments"][1]["gaits"] == {}
