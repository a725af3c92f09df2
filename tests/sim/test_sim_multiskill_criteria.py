"""scripts/multiskill_criteria.py: which eval cells miss the four-skill targets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from scripts.multiskill_criteria import cell_misses, tally


def _trial(gait: str, share: float = 1.0, fell: bool = False) -> dict:
    rest = {"trot": 1.0 - share} if gait != "trot" and share < 1.0 else {}
    return {"fell": fell, "gait_share": {gait: share, **rest}}


def _result(trials: list[dict], ev: float = 10.0, vx: float = 0.5, yaw: float = 0.0) -> dict:
    goal = {"vx": vx, "yaw_rate": yaw, "height": 0.27}
    return {"name": "g", "goal": goal, "ev_pct_mean": ev, "per_trial": trials}


def test_a_forward_cell_with_two_gaits_each_leading_two_trials_meets_the_targets() -> None:
    trials = [_trial("trot")] * 8 + [_trial("pace")] * 2
    assert cell_misses(_result(trials), other_description=False) == []


def test_each_target_is_missed_on_its_own() -> None:
    one_gait = [_trial("trot")] * 9 + [_trial("pace")]
    assert cell_misses(_result(one_gait), False) == ["gaits trot 9, pace 1"]
    assert cell_misses(_result(one_gait, yaw=0.3), False) == []  # turns need no second gait
    mixed = [_trial("trot")] * 5 + [_trial("pace")] * 4 + [_trial("bound", share=0.6)]
    assert cell_misses(_result(mixed), False) == ["1 under 90% in one gait"]
    fell = [_trial("trot")] * 5 + [_trial("pace")] * 4 + [_trial("pace", fell=True)]
    assert cell_misses(_result(fell, ev=20.5), False) == ["1 fell", "E_v 20.5"]


def test_another_description_counts_only_falls_and_tracking(tmp_path: Path) -> None:
    one_gait_impure = [_trial("bound", share=0.5)] * 10
    assert cell_misses(_result(one_gait_impure), other_description=True) == []
    run = {"model": "other.xml", "results": [_result(one_gait_impure, ev=25.0)]}
    (tmp_path / "variant.json").write_text(json.dumps(run))
    result = tally([tmp_path / "variant.json"])
    assert (result.cells, result.trials, result.falls) == (1, 10, 0)
    assert result.missed == ["variant g: E_v 25.0"]


def test_walk_targets_ask_for_trot_and_pace_and_tighter_tracking() -> None:
    from scripts.multiskill_criteria import WALK

    trot_pace = [_trial("trot")] * 7 + [_trial("pace")] * 2 + [_trial("bound", share=0.6)]
    assert cell_misses(_result(trot_pace, ev=14.9), False, WALK) == []  # purity is not item 4
    trot_bound = [_trial("trot")] * 6 + [_trial("bound")] * 3 + [_trial("pace")]
    assert cell_misses(_result(trot_bound), False, WALK) == ["gaits trot 6, bound 3, pace 1"]
    assert cell_misses(_result(trot_pace, ev=15.5), False, WALK) == ["E_v 15.5"]
    assert cell_misses(_result(trot_pace, ev=15.5), True, WALK) == []  # item 8 allows 20 %


def test_tally_counts_the_dominant_gaits_of_forward_trials_on_the_go1(tmp_path: Path) -> None:
    forward = _result([_trial("trot")] * 6 + [_trial("pace")] * 4)
    turn = _result([_trial("pace")] * 10, yaw=0.3)
    (tmp_path / "go1.json").write_text(json.dumps({"model": None, "results": [forward, turn]}))
    (tmp_path / "other.json").write_text(json.dumps({"model": "x.xml", "results": [forward]}))
    result = tally([tmp_path / "go1.json", tmp_path / "other.json"])
    assert result.forward_leads == {"trot": 6, "pace": 4}
    assert result.cell_leads == ["go1 g: trot 6, pace 4"]


def test_pass_probability_is_the_exact_binomial_chance_of_the_gait_rule() -> None:
    from math import comb

    from scripts.multiskill_criteria import MULTISKILL, WALK, pass_probability

    # Trot and pace at even odds: the walk's rule fails only when one of them leads 0 or 1 of 10.
    assert pass_probability({"trot": 0.5, "pace": 0.5}, 10, WALK) == pytest.approx(1 - 22 / 1024)
    # A quarter pace: the cell misses when pace leads at most one trial (trot cannot fall that low).
    p = 0.25
    low = sum(comb(10, k) * p**k * (1 - p) ** (10 - k) for k in (0, 1))
    high = sum(comb(10, k) * p**k * (1 - p) ** (10 - k) for k in (9, 10))
    both = {"trot": 1 - p, "pace": p}
    assert pass_probability(both, 10, MULTISKILL) == pytest.approx(1 - low - high)
    assert pass_probability({"trot": 1.0}, 10, MULTISKILL) == 0.0
    # The walk's rule names its gaits: trot and bound at even odds never pass it.
    assert pass_probability({"trot": 0.5, "bound": 0.5}, 10, WALK) == 0.0


def test_chance_lines_compare_expected_and_seen_passing_cells(tmp_path: Path) -> None:
    from scripts.multiskill_criteria import WALK, chance_lines

    even = _result([_trial("trot")] * 5 + [_trial("pace")] * 5)
    lopsided = _result([_trial("trot")] * 9 + [_trial("pace")])
    for name, cell in (("a", even), ("b", lopsided)):
        (tmp_path / f"{name}.json").write_text(json.dumps({"model": None, "results": [cell]}))
    lines = chance_lines(tally([tmp_path / "a.json", tmp_path / "b.json"], WALK), WALK)
    assert lines == [
        "g: pooled trot 14, pace 6 of 20; a 10-trial cell passes the gait rule with p = 0.85: "
        "1.7 of 2 cells expected, 1 seen"
    ]
