"""Markdown table of `diffuseloco eval` JSON files side by side (the tables in docs/results.md).

    .venv/bin/python scripts/results_table.py results/eval/expert_trot.json results/eval/go1_walk_v6n_12m/go1_walk.json

Each cell is stability % / mean E_v % over the trials of one goal; a last row gives the dominant
gait per trial, so one sees whether a policy commits to one gait per trial and which ones it uses.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from sim.evaluation.metrics import dominant_gait


def _cell(result: dict, gaits: bool = False) -> str:
    ev = result["ev_pct_mean"]
    cell = f"{result['stability_pct']:.0f} / {'—' if ev is None else f'{ev:.1f}'}"
    if gaits:  # dominant gait per trial of this goal, and the worst within-trial share of it
        counts = Counter(dominant_gait(t["gait_share"]) for t in result["per_trial"])
        purity = min(
            (max(t["gait_share"].values()) for t in result["per_trial"] if t["gait_share"]),
            default=0.0,
        )
        cell += " (" + ", ".join(f"{g} {n}" for g, n in counts.most_common())
        cell += f"; ≥ {purity:.0%} in one gait)"
    return cell


def _gaits(results: list[dict]) -> str:
    dominant = Counter(dominant_gait(t["gait_share"]) for r in results for t in r["per_trial"])
    return ", ".join(f"{g} {n}" for g, n in dominant.most_common())


def table(paths: list[Path], gaits: bool = False) -> str:
    runs = [(p.stem, json.loads(p.read_text())) for p in paths]
    goals = [r["name"] for r in runs[0][1]["results"]]
    lines = ["| goal | " + " | ".join(name for name, _ in runs) + " |"]
    lines.append("|---" * (len(runs) + 1) + "|")
    for i, goal in enumerate(goals):
        lines.append(
            f"| {goal} | " + " | ".join(_cell(d["results"][i], gaits) for _, d in runs) + " |"
        )
    lines.append(
        "| dominant gait per trial | " + " | ".join(_gaits(d["results"]) for _, d in runs) + " |"
    )
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", nargs="+", type=Path)
    parser.add_argument(
        "--gaits", action="store_true", help="add each goal's dominant gaits per trial to its cell"
    )
    args = parser.parse_args()
    print(table(args.json, args.gaits))
