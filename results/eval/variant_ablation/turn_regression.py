"""What sets the shipped policies' turn rate under randomized dynamics: a least-squares fit of each
turn trial's yaw-rate ratio (mean yaw rate after 3 s ÷ commanded, signed) on its drawn dynamics.

    .venv/bin/python results/eval/variant_ablation/turn_regression.py

Inputs: the committed paper-suite runs on eval seeds 0-2 (nominal description, no heading hold),
the two turn goals, trials that did not fall. Each coefficient is the change of the ratio per
standard deviation of that parameter over the trials, with its standard error.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sim.randomization import Dynamics

ROOT = Path(__file__).resolve().parents[3]
RUNS = {
    "go1_walk": (
        "results/eval/go1_walk_v6n_12m/go1_walk.json",
        "results/eval/go1_walk_v6n_12m/go1_walk_seed1.json",
        "results/eval/go1_walk_v6n_12m/go1_walk_seed2.json",
    ),
    "go1_walk_h16_6m": (  # the 6 M h = 16 walking default of the last release
        "results/eval/go1_walk_h16_6m/go1_walk.json",
        "results/eval/go1_walk_h16_6m/go1_walk_seed1.json",
        "results/eval/go1_walk_h16_6m/go1_walk_seed2.json",
    ),
    "go1_walk_h8": (  # the h = 8 walking default, two releases back
        "results/eval/go1_walk_h8_v6n_s1/go1_walk.json",
        "results/eval/go1_walk_h8_v6n_s1/go1_walk_seed1.json",
        "results/eval/action_noise/walk_v6n_6m_trainseed1_seed2.json",
    ),
    "go1_multiskill": (
        "results/eval/go1_multiskill.json",
        "results/eval/go1_multiskill_seed1.json",
        "results/eval/go1_multiskill_seed2.json",
    ),
    "go1_multiskill_h16_16m": (  # the 16 M four-gait file shipped before
        "results/eval/go1_multiskill_h16_16m/go1_multiskill.json",
        "results/eval/go1_multiskill_h16_16m/go1_multiskill_seed1.json",
        "results/eval/go1_multiskill_h16_16m/go1_multiskill_seed2.json",
    ),
}


def turn_trials(paths: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(N, F) drawn dynamics (every `Dynamics` field) and (N,) yaw-rate ratios of the turn trials
    that stayed up."""
    rows, ratios = [], []
    for path in paths:
        for result in json.loads((ROOT / path).read_text())["results"]:
            commanded = result["goal"]["yaw_rate"]
            if commanded == 0.0:
                continue
            for trial in result["per_trial"]:
                if trial["fell"] or trial["mean_yaw_rate"] is None:
                    continue
                rows.append([trial["dynamics"][f] for f in Dynamics.field_names()])
                ratios.append(trial["mean_yaw_rate"] / commanded)
    return np.array(rows), np.array(ratios)


def fit(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (intercept first, then per standard deviation) and their standard errors."""
    design = np.c_[np.ones(len(y)), (x - x.mean(0)) / x.std(0)]
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    residual = y - design @ coef
    dof = len(y) - design.shape[1]
    cov = np.linalg.inv(design.T @ design) * (residual @ residual / dof)
    return coef, np.sqrt(np.diag(cov))


def main() -> None:
    print("| parameter | " + " | ".join(f"`{name}`" for name in RUNS) + " |")
    print("|---|" + "---|" * len(RUNS))
    fits = {}
    for name, paths in RUNS.items():
        x, y = turn_trials(paths)
        varied = x.std(0) > 0  # the fields drawn per trial (noise levels and kicks are fixed)
        parameters = [f for f, v in zip(Dynamics.field_names(), varied, strict=True) if v]
        fits[name] = (fit(x[:, varied], y), len(y), x[:, varied].std(0), parameters)
    print(
        "| mean ratio (trials) | "
        + " | ".join(f"{c[0]:.3f} ± {s[0]:.3f} ({n})" for (c, s), n, _, _ in fits.values())
        + " |"
    )
    names = [fitted[3] for fitted in fits.values()]
    if any(n != names[0] for n in names):
        raise SystemExit(f"the runs drew different dynamics fields: {names}")
    for i, parameter in enumerate(names[0], start=1):
        cells = [
            f"{c[i]:+.3f} ± {s[i]:.3f} per {sd[i - 1]:.2f}" for (c, s), _, sd, _ in fits.values()
        ]
        print(f"| {parameter} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
