"""Trials that stayed up but never walked: a moving goal, and the robot covered under 1 m in the trial.

    .venv/bin/python results/eval/history/stalled_trials.py EVAL_JSON...

A trial ends when it has covered its distance or its time is up, so a stalled one runs its full
time standing. Prints each file's stalled and fallen counts of its trials with a moving goal.
Written for walk_handover_rule.md's training seed 1, which stood still in about 40 % of its trials.
"""

import argparse
import json

STALL_DISTANCE_M = 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    args = parser.parse_args()
    totals = [0, 0, 0]
    for path in args.files:
        with open(path) as f:
            report = json.load(f)
        trials = [
            t
            for row in report["results"]
            if row["goal"]["vx"] != 0.0 or row["goal"]["yaw_rate"] != 0.0
            for t in row["per_trial"]
        ]
        stalled = sum(not t["fell"] and t["distance_m"] < STALL_DISTANCE_M for t in trials)
        fell = sum(t["fell"] for t in trials)
        print(f"{path}: {stalled} stalled, {fell} fell, of {len(trials)}")
        for i, n in enumerate((stalled, fell, len(trials))):
            totals[i] += n
    print(f"all: {totals[0]} stalled, {totals[1]} fell, of {totals[2]}")


if __name__ == "__main__":
    main()
