"""The multimodality ablation table: one row per results/eval/ablations/NAME (scripts/ablation.sh).

    .venv/bin/python scripts/ablation_table.py > results/eval/ablations/table.md

Per ablation: the training flags beyond the shared recipe, the budget, the start-plan census
(share of draws near each expert, between them, λ mean ± std) and the mid-episode fit (median
distance of the plans to the source expert's own next actions), then, where the paper suite was
run, stability / E_v per goal and the dominant gaits of its trials.
"""

from __future__ import annotations

import argparse
import json
import shlex
from collections import Counter
from pathlib import Path

SHARED = {"--data", "--out", "--lr", "--num-threads", "--no-progress"}


def _flags(command: str) -> tuple[str, str]:
    args = shlex.split(command)[2:]  # drop the program and `train`
    budget, extra, i = "", [], 0
    while i < len(args):
        a = args[i]
        value = args[i + 1] if i + 1 < len(args) and not args[i + 1].startswith("--") else None
        if a == "--samples":
            budget = f"{int(value) / 1e6:g} M samples"
        elif a not in SHARED:
            extra.append(a if value is None else f"{a} {value}")
        i += 1 if value is None else 2
    return " ".join(extra), budget


def _census(path: Path) -> str:
    rep = json.loads(path.read_text())
    s = rep["start"]["summary"]["all"]
    near = " / ".join(f"{v:.0%}" for v in s["near_share"].values())
    lam = s.get("lambda")
    lam_txt = f"{lam['mean']:.2f} ± {lam['std']:.2f}" if lam else "—"
    mid = rep["mid"]["summary"]
    fit = " / ".join(f"{v['distance_median']:.2f}" for k, v in mid.items() if isinstance(v, dict))
    return f"{near} | {s['between_share']:.0%} | {lam_txt} | {fit}"


def _paper(path: Path) -> str:
    if not path.is_file():
        return "not run"
    data = json.loads(path.read_text())
    cells, dominant = [], Counter()
    for r in data["results"]:
        ev = r["ev_pct_mean"]
        cells.append(f"{r['stability_pct']:.0f}/{'—' if ev is None else f'{ev:.0f}'}")
        for t in r["per_trial"]:
            dominant[
                max(t["gait_share"], key=t["gait_share"].get) if t["gait_share"] else "none"
            ] += 1
    gaits = ", ".join(f"{g} {n}" for g, n in dominant.most_common())
    return f"{' '.join(cells)} ({gaits})"


def table(root: Path) -> str:
    lines = [
        "| ablation | flags beyond the shared recipe | budget | start draws near trot / pace "
        "| between | λ (trot 0, pace 1) | mid-episode median distance trot / pace (rad) "
        "| paper suite stability/E_v per goal (dominant gaits) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for d in sorted(p for p in root.iterdir() if (p / "census.json").is_file()):
        cmd = (d / "train_command.txt").read_text().strip()
        flags, budget = _flags(cmd)
        lines.append(
            f"| {d.name} | `{flags}` | {budget} | {_census(d / 'census.json')} "
            f"| {_paper(d / 'paper.json')} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default="results/eval/ablations")
    args = parser.parse_args(argv)
    print(table(Path(args.root)))


if __name__ == "__main__":
    main()
