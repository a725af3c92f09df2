"""Markdown table of `diffuseloco eval` JSON files side by side (the README's tables).

    .venv/bin/python scripts/results_table.py results/eval/expert_trot.json results/eval/go1_walk.json

Each cell is stability % / mean E_v % over the trials of one goal; a last row gives the dominant
gait per trial, so one sees whether a policy commits to one gait per trial and which ones it uses.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path


def _cell(result: dict) -> str:
    ev = result["ev_pct_mean"]
    return f"{result['stability_pct']:.0f} / {'—' if ev is None else f'{ev:.1f}'}"


def _gaits(results: list[dict]) -> str:
    dominant = Counter(
        max(t["gait_share"], key=t["gait_share"].get) if t["gait_share"] else "none"
        for r in results
        for t in r["per_trial"]
    )
    return ", ".join(f"{g} {n}" for g, n in dominant.most_common())


def table(paths: list[Path]) -> str:
    runs = [(p.stem, json.loads(p.read_text())) for p in paths]
    goals = [r["name"] for r in runs[0][1]["results"]]
    lines = ["| goal | " + " | ".join(name for name, _ in runs) + " |"]
    lines.append("|---" * (len(runs) + 1) + "|")
    for i, goal in enumerate(goals):
        lines.append(f"| {goal} | " + " | ".join(_cell(d["results"][i]) for _, d in runs) + " |")
    lines.append(
        "| dominant gait per trial | " + " | ".join(_gaits(d["results"]) for _, d in runs) + " |"
    )
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", nargs="+", type=Path)
    print(table(parser.parse_args().json))
