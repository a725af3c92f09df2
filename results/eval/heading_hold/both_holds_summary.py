"""Question 16's table: the transitions suite with both robot holds against the stand hold alone.

    .venv/bin/python results/eval/heading_hold/both_holds_summary.py

Per checkpoint and schedule over eval seeds 0-2 (15 trials): stable trials, each moving segment's E_v
(mean over the three seeds' per-segment means) and the trials with a gait switch between segments.
Both holds: `both_holds.sh`; the stand hold alone: results/eval/stand_hold/run.sh's files.
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
CASES = {
    "stand hold": "results/eval/stand_hold/{name}_transitions_after1_seed{seed}.json",
    "**both holds**": "results/eval/heading_hold/{name}_transitions_both_holds_seed{seed}.json",
}


def schedule_rows(name: str, pattern: str) -> dict[str, tuple[int, int, list[float], int]]:
    """schedule -> (stable trials, trials, per-segment E_v means, trials with a switch)."""
    rows: dict[str, list] = {}
    for seed in (0, 1, 2):
        run = json.loads((ROOT / pattern.format(name=name, seed=seed)).read_text())
        for result in run["results"]:
            stable = round(result["trials"] * result["stability_pct"] / 100.0)
            evs = [s["ev_pct_mean"] for s in result["segments"] if not s["stop"]]
            row = rows.setdefault(result["name"], [0, 0, [[] for _ in evs], 0])
            row[0] += stable
            row[1] += result["trials"]
            for k, ev in enumerate(evs):
                row[2][k].append(ev)
            row[3] += result["trials_with_a_switch"]
    return {
        schedule: (s, n, [sum(e) / len(e) for e in evs], sw)
        for schedule, (s, n, evs, sw) in rows.items()
    }


def main() -> None:
    print(
        "| checkpoint | holds | schedule | stable | moving segments' E_v % | trials with a switch |"
    )
    print("|---|---|---|---|---|---|")
    for name in ("go1_walk", "go1_multiskill"):
        for case, pattern in CASES.items():
            for schedule, (stable, n, evs, switched) in schedule_rows(name, pattern).items():
                ev = " / ".join(f"{e:.1f}" for e in evs)
                print(f"| `{name}` | {case} | {schedule} | {stable} / {n} | {ev} | {switched} |")


if __name__ == "__main__":
    main()
