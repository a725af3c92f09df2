"""Which cells of `diffuseloco eval` JSON files miss issue 17's targets (items 3, 4 and 8).

    .venv/bin/python -m scripts.multiskill_criteria results/eval/history/multiskill_h16_16m_s0_ddp_seed*.json
    .venv/bin/python -m scripts.multiskill_criteria --walk results/eval/go1_walk_v6n_12m/go1_walk*.json

A cell (one goal of one file, 10 trials) on the Go1 description misses the four-skill targets
(item 3) when a trial fell, its E_v is above 20 %, a trial spent under 90 % of its time in one gait,
or, on a forward goal (vx > 0, no yaw), fewer than two gaits are each the dominant gait of at least
20 % of its trials. With `--walk` it misses the walking default's (item 4) when a trial fell, E_v is
above 15 %, or on a forward goal trot or pace leads fewer than 20 % of the trials. On another
description (`--model`) only falls and E_v above 20 % count, as item 8 asks. Prints each miss and
the totals.

`--chance` reads the gait rule as a draw: if every trial of a forward goal picks its dominant gait
independently with the shares pooled over the files, how many of that goal's cells would pass the
rule by chance (exact multinomial), against how many did. A policy whose pooled shares meet the
rule still misses some 10-trial cells; the printout says how many to expect.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from dataclasses import dataclass
from itertools import product
from math import factorial, prod
from pathlib import Path

from sim.evaluation.metrics import dominant_gait

GAIT_SHARE = 0.2
MIN_GAITS = 2
DESCRIPTION_EV_LIMIT_PCT = 20.0  # item 8, for both policies


@dataclass(frozen=True)
class Targets:
    """One policy's targets on the Go1 description."""

    ev_limit_pct: float
    purity: float | None  # least share of a trial in its dominant gait, or no such target
    gaits: tuple[str, ...] | None  # these gaits must each lead; None: any MIN_GAITS gaits


MULTISKILL = Targets(ev_limit_pct=20.0, purity=0.9, gaits=None)  # item 3
WALK = Targets(ev_limit_pct=15.0, purity=None, gaits=("trot", "pace"))  # item 4


@dataclass(frozen=True)
class Tally:
    cells: int
    missed: list[str]
    trials: int
    falls: int
    forward_leads: Counter  # dominant gait of each forward-goal trial on the Go1 description
    cell_leads: list[str]  # the same per forward cell
    goal_cells: dict[str, list[Counter]]  # forward goal name -> each cell's leads, Go1 description


def forward_leads(result: dict) -> Counter | None:
    """The dominant gait of each trial of a forward goal (vx > 0, no yaw); None for other goals."""
    goal = result["goal"]
    if goal["vx"] > 0 and goal["yaw_rate"] == 0:
        return Counter(dominant_gait(t["gait_share"]) for t in result["per_trial"])
    return None


def cell_misses(result: dict, other_description: bool, targets: Targets = MULTISKILL) -> list[str]:
    """The targets one goal's result misses, as short reasons (empty when it meets them all)."""
    trials = result["per_trial"]
    reasons = []
    if any(t["fell"] for t in trials):
        reasons.append(f"{sum(t['fell'] for t in trials)} fell")
    ev = result["ev_pct_mean"]
    limit = DESCRIPTION_EV_LIMIT_PCT if other_description else targets.ev_limit_pct
    if ev is None or ev > limit:
        reasons.append(f"E_v {ev if ev is None else round(ev, 1)}")
    if other_description:
        return reasons
    if targets.purity is not None:
        impure = sum(max(t["gait_share"].values(), default=0.0) < targets.purity for t in trials)
        if impure:
            reasons.append(f"{impure} under {targets.purity:.0%} in one gait")
    counts = forward_leads(result)
    if counts is not None and not gaits_meet(counts, len(trials), targets):
        reasons.append("gaits " + _counts(counts))
    return reasons


def gaits_meet(counts: Counter, trials: int, targets: Targets) -> bool:
    """Whether one forward cell's dominant-gait counts meet the gait rule."""
    leading = {g for g, n in counts.items() if n >= GAIT_SHARE * trials}
    if targets.gaits is None:
        return len(leading) >= MIN_GAITS
    return leading >= set(targets.gaits)


def pass_probability(shares: dict[str, float], trials: int, targets: Targets) -> float:
    """P(a cell of `trials` independent trials meets the gait rule), each trial's dominant gait
    drawn from `shares` (gait -> probability, summing to 1): exact, over every count vector."""
    gaits = list(shares)
    total = 0.0
    for counts in product(range(trials + 1), repeat=len(gaits)):
        if sum(counts) != trials:
            continue
        drawn = Counter(dict(zip(gaits, counts, strict=True)))
        ways = factorial(trials) / prod(factorial(n) for n in counts)
        p = ways * prod(shares[g] ** n for g, n in drawn.items())
        if p and gaits_meet(drawn, trials, targets):
            total += p
    return total


def tally(paths: list[Path], targets: Targets = MULTISKILL) -> Tally:
    cells, missed, trials, falls, leads, cell_leads = 0, [], 0, 0, Counter(), []
    goal_cells: dict[str, list[Counter]] = defaultdict(list)
    for path in paths:
        run = json.loads(path.read_text())
        other_description = run.get("model") is not None
        for result in run["results"]:
            cells += 1
            trials += len(result["per_trial"])
            falls += sum(t["fell"] for t in result["per_trial"])
            reasons = cell_misses(result, other_description, targets)
            if reasons:
                missed.append(f"{path.stem} {result['name']}: {'; '.join(reasons)}")
            counts = None if other_description else forward_leads(result)
            if counts is not None:
                leads.update(counts)
                cell_leads.append(f"{path.stem} {result['name']}: {_counts(counts)}")
                goal_cells[result["name"]].append(counts)
    return Tally(cells, missed, trials, falls, leads, cell_leads, dict(goal_cells))


def chance_lines(result: Tally, targets: Targets) -> list[str]:
    """Per forward goal: pooled leads, and cells passing the gait rule, expected against seen."""
    lines = []
    for name, cells in sorted(result.goal_cells.items()):
        pooled = sum(cells, Counter())
        n = pooled.total()
        per_cell = round(n / len(cells))  # the suites run the same trial count in every cell
        p = pass_probability({g: k / n for g, k in pooled.items()}, per_cell, targets)
        seen = sum(gaits_meet(c, c.total(), targets) for c in cells)
        lines.append(
            f"{name}: pooled {_counts(pooled)} of {n}; a {per_cell}-trial cell passes the gait "
            f"rule with p = {p:.2f}: {p * len(cells):.1f} of {len(cells)} cells expected, {seen} seen"
        )
    return lines


def _counts(counts: Counter) -> str:
    return ", ".join(f"{g} {n}" for g, n in counts.most_common())


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", nargs="+", type=Path)
    parser.add_argument("--walk", action="store_true", help="item 4's targets (trot and pace)")
    parser.add_argument("--leads", action="store_true", help="print each forward cell's leads")
    parser.add_argument(
        "--chance", action="store_true", help="cells expected to pass the gait rule by chance"
    )
    args = parser.parse_args()
    targets = WALK if args.walk else MULTISKILL
    result = tally(args.json, targets)
    if args.leads:
        print("\n".join(result.cell_leads))
    print("\n".join(result.missed))
    print(
        f"{len(result.missed)} of {result.cells} cells missed; "
        f"{result.falls} of {result.trials} trials fell"
    )
    total = result.forward_leads.total()
    print(f"dominant gait of the {total} forward-goal trials: {_counts(result.forward_leads)}")
    if args.chance:
        print("\n".join(chance_lines(result, targets)))
