"""Question 18's table (goal_changes_rule.md): the goal_changes suite with both robot holds against the
stand hold alone, per shipped DDPM over eval seeds 0-2 (5 trials per schedule and seed).

    .venv/bin/python results/eval/heading_hold/goal_changes_summary.py [--gains 1 0]

Per checkpoint and heading gain: falls; the mean |yaw rate| over the completed straight segments that
follow a turn (steady part, after 1.5 s); the mean E_v of the completed turn segments and of the
straight ones. `--gains` names the files' `heading{gain}` tags (a candidate hold adds its own).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
PATTERN = "{name}_goal_changes_heading{gain}_seed{seed}.json"


def is_turn(vx: float, yaw_rate: float) -> bool:
    return yaw_rate != 0.0


def is_straight(vx: float, yaw_rate: float) -> bool:
    return yaw_rate == 0.0 and vx != 0.0


def _goal(segment: dict) -> tuple[float, float]:
    return segment["goal"]["vx"], segment["goal"]["yaw_rate"]


def tally(runs: list[dict]) -> dict[str, float]:
    """Falls, trials and the three means over every trial of `runs` (eval JSON files)."""
    falls = trials = 0
    after_turn_yaw, turn_ev, straight_ev = [], [], []
    for run in runs:
        for result in run["results"]:
            for trial in result["per_trial"]:
                trials += 1
                falls += bool(trial["fell"])
                segments = trial["segments"]
                for before, segment in zip([None, *segments], segments, strict=False):
                    if not segment["completed"] or segment["ev_pct"] is None:
                        continue
                    if is_turn(*_goal(segment)):
                        turn_ev.append(segment["ev_pct"])
                    elif is_straight(*_goal(segment)):
                        straight_ev.append(segment["ev_pct"])
                        if before is not None and is_turn(*_goal(before)):
                            after_turn_yaw.append(abs(segment["mean_yaw_rate"]))
    return {
        "falls": falls,
        "trials": trials,
        "after_turn_abs_yaw": float(np.mean(after_turn_yaw)),
        "after_turn_segments": len(after_turn_yaw),
        "turn_ev": float(np.mean(turn_ev)),
        "straight_ev": float(np.mean(straight_ev)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gains", nargs="+", default=["1", "0"])
    args = parser.parse_args()
    print(
        "| checkpoint | heading gain | falls | mean abs yaw rate, straights after a turn (rad/s) "
        "| turn segments' E_v % | straight segments' E_v % |"
    )
    print("|---|---|---|---|---|---|")
    for name in ("go1_walk", "go1_multiskill"):
        for gain in args.gains:
            paths = [ROOT / PATTERN.format(name=name, gain=gain, seed=s) for s in (0, 1, 2)]
            if not all(p.exists() for p in paths):
                print(f"| `{name}` | {gain} | (missing files) | | | |")
                continue
            t = tally([json.loads(p.read_text()) for p in paths])
            print(
                f"| `{name}` | {gain} | {t['falls']} / {t['trials']} | {t['after_turn_abs_yaw']:.3f} "
                f"({t['after_turn_segments']}) | {t['turn_ev']:.1f} | {t['straight_ev']:.1f} |"
            )


if __name__ == "__main__":
    main()
