"""The heading hold's effect on the shipped checkpoints, printed from committed eval JSON files.

    .venv/bin/python results/eval/heading_hold/summary.py

One row per checkpoint and case: stable trials, the worst goal's E_v, and the two turns' E_v,
without the hold (the files the README's tables cite) and with it (`run.sh` in this folder; the
h = 8 walking default's runs in go1_walk_h8/, the 6 M h = 16 file's in go1_walk_h16_6m/, the 12 M
walk shipped until 2026-12-24 in go1_walk_v6n_12m/, the 16 M four-gait file's in
go1_multiskill_h16_16m/). `run.sh` runs the second description on eval seeds 0 and 1; go1_walk's
eval seed 2 there was run alone: `diffuseloco eval --policy checkpoint:checkpoints/go1_walk.onnx --suite
paper --trials 10 --seed 2 --heading-gain 1 --model sim/assets/go1_variant_damped_soft.xml --json
results/eval/heading_hold/go1_walk_variant_seed2.json`.
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).resolve().parent
H8 = "results/eval/go1_walk_h8_v6n_s1"  # the h = 8 walking default, two releases back
H16_6M = "results/eval/go1_walk_h16_6m"  # the 6 M h = 16 walking default of the last release
V6N_12M = "results/eval/go1_walk_v6n_12m"  # the 12 M walk shipped until 2026-12-24
MS_16M = "results/eval/go1_multiskill_h16_16m"  # the 16 M four-gait file shipped before
# (checkpoint, case) -> the committed run without the hold, and the one with it (run.sh).
RUNS = {
    ("go1_walk", "seed0"): ("results/eval/go1_walk.json", f"{HERE}/go1_walk_seed0.json"),
    ("go1_walk", "seed1"): ("results/eval/go1_walk_seed1.json", f"{HERE}/go1_walk_seed1.json"),
    ("go1_walk", "seed2"): ("results/eval/go1_walk_seed2.json", f"{HERE}/go1_walk_seed2.json"),
    ("go1_walk", "variant_seed0"): (
        "results/eval/go1_walk_variant10.json",
        f"{HERE}/go1_walk_variant_seed0.json",
    ),
    ("go1_walk", "variant_seed1"): (
        "results/eval/go1_walk_variant10_seed1.json",
        f"{HERE}/go1_walk_variant_seed1.json",
    ),
    ("go1_walk", "variant_seed2"): (
        "results/eval/history/walk_h16_12m_instride_even_s0_variant10_seed2.json",
        f"{HERE}/go1_walk_variant_seed2.json",
    ),
    ("go1_walk_v6n_12m", "seed0"): (
        f"{V6N_12M}/go1_walk.json",
        f"{HERE}/go1_walk_v6n_12m/go1_walk_seed0.json",
    ),
    ("go1_walk_v6n_12m", "seed1"): (
        f"{V6N_12M}/go1_walk_seed1.json",
        f"{HERE}/go1_walk_v6n_12m/go1_walk_seed1.json",
    ),
    ("go1_walk_v6n_12m", "seed2"): (
        f"{V6N_12M}/go1_walk_seed2.json",
        f"{HERE}/go1_walk_v6n_12m/go1_walk_seed2.json",
    ),
    ("go1_walk_v6n_12m", "variant_seed0"): (
        f"{V6N_12M}/go1_walk_variant10.json",
        f"{HERE}/go1_walk_v6n_12m/go1_walk_variant_seed0.json",
    ),
    ("go1_walk_v6n_12m", "variant_seed1"): (
        f"{V6N_12M}/go1_walk_variant10_seed1.json",
        f"{HERE}/go1_walk_v6n_12m/go1_walk_variant_seed1.json",
    ),
    ("go1_walk_h16_6m", "seed0"): (
        f"{H16_6M}/go1_walk.json",
        f"{HERE}/go1_walk_h16_6m/go1_walk_seed0.json",
    ),
    ("go1_walk_h16_6m", "seed1"): (
        f"{H16_6M}/go1_walk_seed1.json",
        f"{HERE}/go1_walk_h16_6m/go1_walk_seed1.json",
    ),
    ("go1_walk_h16_6m", "seed2"): (
        f"{H16_6M}/go1_walk_seed2.json",
        f"{HERE}/go1_walk_h16_6m/go1_walk_seed2.json",
    ),
    ("go1_walk_h16_6m", "variant_seed0"): (
        f"{H16_6M}/go1_walk_variant10.json",
        f"{HERE}/go1_walk_h16_6m/go1_walk_variant_seed0.json",
    ),
    ("go1_walk_h16_6m", "variant_seed1"): (
        f"{H16_6M}/go1_walk_variant10_seed1.json",
        f"{HERE}/go1_walk_h16_6m/go1_walk_variant_seed1.json",
    ),
    ("go1_walk_h8", "seed0"): (
        f"{H8}/go1_walk.json",
        f"{HERE}/go1_walk_h8/go1_walk_seed0.json",
    ),
    ("go1_walk_h8", "seed1"): (
        f"{H8}/go1_walk_seed1.json",
        f"{HERE}/go1_walk_h8/go1_walk_seed1.json",
    ),
    ("go1_walk_h8", "seed2"): (
        "results/eval/action_noise/walk_v6n_6m_trainseed1_seed2.json",
        f"{HERE}/go1_walk_h8/go1_walk_seed2.json",
    ),
    ("go1_walk_h8", "variant_seed0"): (
        f"{H8}/go1_walk_variant10.json",
        f"{HERE}/go1_walk_h8/go1_walk_variant_seed0.json",
    ),
    ("go1_walk_h8", "variant_seed1"): (
        f"{H8}/go1_walk_variant10_seed1.json",
        f"{HERE}/go1_walk_h8/go1_walk_variant_seed1.json",
    ),
    ("go1_multiskill", "seed0"): (
        "results/eval/go1_multiskill.json",
        f"{HERE}/go1_multiskill_seed0.json",
    ),
    ("go1_multiskill", "seed1"): (
        "results/eval/go1_multiskill_seed1.json",
        f"{HERE}/go1_multiskill_seed1.json",
    ),
    ("go1_multiskill", "seed2"): (
        "results/eval/go1_multiskill_seed2.json",
        f"{HERE}/go1_multiskill_seed2.json",
    ),
    ("go1_multiskill", "variant_seed0"): (
        "results/eval/go1_multiskill_variant10.json",
        f"{HERE}/go1_multiskill_variant_seed0.json",
    ),
    ("go1_multiskill", "variant_seed1"): (
        "results/eval/go1_multiskill_variant10_seed1.json",
        f"{HERE}/go1_multiskill_variant_seed1.json",
    ),
    ("go1_multiskill_h16_16m", "seed0"): (
        f"{MS_16M}/go1_multiskill.json",
        f"{HERE}/go1_multiskill_h16_16m/go1_multiskill_seed0.json",
    ),
    ("go1_multiskill_h16_16m", "seed1"): (
        f"{MS_16M}/go1_multiskill_seed1.json",
        f"{HERE}/go1_multiskill_h16_16m/go1_multiskill_seed1.json",
    ),
    ("go1_multiskill_h16_16m", "seed2"): (
        f"{MS_16M}/go1_multiskill_seed2.json",
        f"{HERE}/go1_multiskill_h16_16m/go1_multiskill_seed2.json",
    ),
    ("go1_multiskill_h16_16m", "variant_seed0"): (
        f"{MS_16M}/go1_multiskill_variant10.json",
        f"{HERE}/go1_multiskill_h16_16m/go1_multiskill_variant_seed0.json",
    ),
    ("go1_multiskill_h16_16m", "variant_seed1"): (
        f"{MS_16M}/go1_multiskill_variant10_seed1.json",
        f"{HERE}/go1_multiskill_h16_16m/go1_multiskill_variant_seed1.json",
    ),
}


def _row(path: Path) -> str:
    results = json.loads(path.read_text())["results"]
    trials = sum(len(r["per_trial"]) for r in results)
    stable = sum(not t["fell"] for r in results for t in r["per_trial"])
    evs = {r["name"]: r["ev_pct_mean"] for r in results}
    worst = max(evs, key=lambda n: evs[n] or 0.0)
    turns = " / ".join(f"{evs[n]:.1f}" for n in ("turn_left_0.3", "turn_right_0.3"))
    return f"{stable} / {trials} | {evs[worst]:.1f} ({worst}) | {turns}"


def main() -> None:
    print("| checkpoint | case | hold | stable | worst E_v % (goal) | turn left / right E_v % |")
    print("|---|---|---|---|---|---|")
    for (name, case), (without, held) in RUNS.items():
        print(f"| `{name}` | {case} | off | {_row(ROOT / without)} |")
        if Path(held).is_file():
            print(f"| `{name}` | {case} | **on** | {_row(Path(held))} |")


if __name__ == "__main__":
    main()
