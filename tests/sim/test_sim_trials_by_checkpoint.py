"""scripts/trials_by_checkpoint.py: the README's "N of N stable" counts."""

from __future__ import annotations

import json
from pathlib import Path

from scripts.trials_by_checkpoint import tally


def _run(
    path: Path,
    checkpoint_id: str,
    seed: int,
    fell: list[bool],
    model: str | None = None,
    kick_interval: float = 0.0,
    joint_damping_scale: float = 1.0,
    hold: dict | None = None,
) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    dynamics = {"kick_interval": kick_interval, "joint_damping_scale": joint_damping_scale}
    trials = [{"fell": f, "dynamics": dynamics} for f in fell]
    run = {
        "checkpoint_id": checkpoint_id,
        "via": "in-process",
        "suite": "paper",
        "seed": seed,
        "model": model,
        "heading_gain": 0.0,
        "results": [{"name": "forward_0.5", "goal": [0.5, 0, 0.27], "per_trial": trials}],
    }
    run |= hold or {}
    path.write_text(json.dumps(run))


def test_counts_trials_and_falls_of_one_checkpoint_once_per_run(tmp_path: Path) -> None:
    _run(tmp_path / "eval/a.json", "abc", 0, [False, True, False])
    _run(tmp_path / "eval/copy/a_again.json", "abc", 0, [False, True, False])  # the same run
    _run(tmp_path / "eval/b.json", "abc", 1, [False, False])
    _run(tmp_path / "eval/variant.json", "abc", 1, [True], model="other.xml")
    # The same run written before the record held the applied values: the draw, not 1.
    _run(tmp_path / "eval/variant_old.json", "abc", 1, [True], "other.xml", joint_damping_scale=3.2)
    _run(tmp_path / "eval/push.json", "abc", 0, [False] * 3, kick_interval=3.0)  # --push, same seed
    _run(tmp_path / "eval/other.json", "xyz", 0, [False] * 5)  # another checkpoint
    (tmp_path / "eval/not_an_eval.json").write_text("[1, 2]")
    (tmp_path / "eval/broken.json").write_text("{")
    trials, falls = tally("abc", tmp_path)
    assert sum(trials.values()) == 9 and sum(falls.values()) == 2
    assert trials["eval"] == 9 and "eval/copy" not in trials


def test_runs_under_another_stand_hold_are_other_trials(tmp_path: Path) -> None:
    _run(tmp_path / "eval/no_hold.json", "abc", 0, [True, False])
    blended = {"stand_after": 1.0}  # written before the record: the 5-tick blend
    _run(tmp_path / "eval/blend5/hold.json", "abc", 0, [False, False], hold=blended)
    recorded = {"after": 1.0, "blend_ticks": 25, "extra_damping": 1.0, "reentry_ticks": 5}
    same = blended | {"stand_hold": recorded}
    _run(tmp_path / "eval/blend5/hold_again.json", "abc", 0, [False, False], hold=same)
    unblended = blended | {"stand_hold": recorded | {"reentry_ticks": 0}}
    _run(tmp_path / "eval/hold/hold.json", "abc", 0, [False, False], hold=unblended)
    trials, falls = tally("abc", tmp_path)
    assert trials == {"eval": 2, "eval/blend5": 2, "eval/hold": 2} and sum(falls.values()) == 1
