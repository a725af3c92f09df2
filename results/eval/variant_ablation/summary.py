"""The turn-rate figures of the README's variant paragraphs, from the committed eval JSON.

Median yaw rate (sign-corrected, 0.3 commanded) and the trials over 0.3 for: the one-difference
descriptions (run.sh), the full variant at 10 trials, the nominal paper suite (eval seed 0), and the
nominal turn trials split by their drawn contact softness (eval seeds 0-1).
    .venv/bin/python results/eval/variant_ablation/summary.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

EVAL = Path(__file__).resolve().parents[1]


def turn_trials(path: Path) -> list[dict]:
    """Per-trial records of the turn goals in one eval JSON, yaw rate made positive."""
    out = []
    for result in json.loads(path.read_text())["results"]:
        yaw = result["goal"]["yaw_rate"]
        if abs(yaw) > 1e-9:
            out += [{**t, "yaw": np.sign(yaw) * t["mean_yaw_rate"]} for t in result["per_trial"]]
    return out


def line(label: str, trials: list[dict]) -> str:
    ys = np.array([t["yaw"] for t in trials])
    return f"{label}: median {np.median(ys):.3f}, over 0.3 in {(ys > 0.3).sum()} of {len(ys)}"


def main() -> None:
    for path in sorted((EVAL / "variant_ablation").glob("*.json")):
        print(line(path.stem, turn_trials(path)))
    for name, folder, variant10 in (
        ("go1_walk", EVAL, EVAL / "go1_walk_variant10.json"),
        (
            "go1_walk_h16_6m",
            EVAL / "go1_walk_h16_6m",
            EVAL / "go1_walk_h16_6m/go1_walk_variant10.json",
        ),
        (
            "go1_walk_h8",
            EVAL / "go1_walk_h8_v6n_s1",
            EVAL / "go1_walk_h8_v6n_s1/go1_walk_variant10.json",
        ),
        ("go1_multiskill", EVAL, EVAL / "go1_multiskill_variant10.json"),
        (
            "go1_multiskill_h16_16m",
            EVAL / "go1_multiskill_h16_16m",
            EVAL / "go1_multiskill_h16_16m/go1_multiskill_variant10.json",
        ),
    ):
        # the earlier files' runs keep the shipped names in their folders
        stem = "go1_walk" if name.startswith("go1_walk") else "go1_multiskill"
        print(line(f"{name} full variant, 10 trials", turn_trials(variant10)))
        print(line(f"{name} nominal, eval seed 0", turn_trials(folder / f"{stem}.json")))
        nominal = turn_trials(folder / f"{stem}.json") + turn_trials(folder / f"{stem}_seed1.json")
        soft = [t for t in nominal if t["dynamics"]["contact_timeconst_scale"] > 2.5]
        print(line(f"{name} nominal seeds 0-1, contact softness > 2.5x", soft))


if __name__ == "__main__":
    main()
