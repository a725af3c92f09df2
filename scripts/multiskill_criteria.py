"""Which cells of `diffuseloco eval` JSON files miss the four-skill targets (issue 17, items 3 and 8).

    .venv/bin/python -m scripts.multiskill_criteria results/eval/history/multiskill_h16_16m_s0_ddp_seed*.json

A cell (one goal of one file, 10 trials) on the Go1 description misses when a trial fell, its E_v
is above 20 %, a trial spent under 90 % of its time in one gait, or, on a forward goal (vx > 0,
no yaw), fewer than two gaits are each the dominant gait of at least 20 % of its trials. On another
description (`--model`) only falls and E_v count, as item 8 asks. Prints each miss and the totals.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from sim.evaluation.metrics import dominant_gait

EV_LIMIT_PCT = 20.0
PURITY = 0.9
GAIT_SHARE = 0.2
MIN_GAITS = 2


@dataclass(frozen=True)
class Tally:
    cells: int
    missed: list[str]
    trials: int
    falls: int


def cell_misses(result: dict, other_description: bool) -> list[str]:
    """The targets one goal's result misses, as short reasons (empty when it meets them all)."""
    trials = result["per_trial"]
    reasons = []
    if any(t["fell"] for t in trials):
        reasons.append(f"{sum(t['fell'] for t in trials)} fell")
    ev = result["ev_pct_mean"]
    if ev is None or ev > EV_LIMIT_PCT:
        reasons.append(f"E_v {ev if ev is None else round(ev, 1)}")
    if other_description:
        return reasons
    impure = sum(max(t["gait_share"].values(), default=0.0) < PURITY for t in trials)
    if impure:
        reasons.append(f"{impure} under {PURITY:.0%} in one gait")
    goal = result["goal"]
    if goal["vx"] > 0 and goal["yaw_rate"] == 0:
        counts = Counter(dominant_gait(t["gait_share"]) for t in trials)
        leading = [g for g, n in counts.items() if n >= GAIT_SHARE * len(trials)]
        if len(leading) < MIN_GAITS:
            reasons.append("gaits " + ", ".join(f"{g} {n}" for g, n in counts.most_common()))
    return reasons


def tally(paths: list[Path]) -> Tally:
    cells, missed, trials, falls = 0, [], 0, 0
    for path in paths:
        run = json.loads(path.read_text())
        for result in run["results"]:
            cells += 1
            trials += len(result["per_trial"])
            falls += sum(t["fell"] for t in result["per_trial"])
            reasons = cell_misses(result, other_description=run.get("model") is not None)
            if reasons:
                missed.append(f"{path.stem} {result['name']}: {'; '.join(reasons)}")
    return Tally(cells, missed, trials, falls)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", nargs="+", type=Path)
    args = parser.parse_args()
    result = tally(args.json)
    print("\n".join(result.missed))
    print(
        f"{len(result.missed)} of {result.cells} cells missed; "
        f"{result.falls} of {result.trials} trials fell"
    )
