"""Does a trial's dynamics draw pick its gait? Trot-led against pace-led forward trials, per parameter.

    .venv/bin/python -m scripts.gait_vs_dynamics results/eval/go1_walk_v6n_12m/go1_walk*.json \
        results/eval/held_out_seeds/go1_walk_seed*.json results/eval/startup_falls/go1_walk_forward_0.7_seed*.json

Reads the per-trial dynamics that `diffuseloco eval` JSONs record (files written before they did
are skipped trial by trial) on forward goals (vx > 0, no yaw) of the Go1 description, splits the
trials by dominant gait, and prints each parameter's means, their standardized difference d (the
difference over the pooled standard deviation) and a two-sided permutation p-value. If the gait
followed the dynamics (say pace on high friction), some d would be large; if the sampler's noise
picks it, all are near 0.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scripts.multiskill_criteria import forward_leads
from sim.evaluation.metrics import dominant_gait

PERMUTATIONS = 2000


@dataclass(frozen=True)
class Contrast:
    parameter: str
    mean_a: float
    mean_b: float
    d: float  # (mean_a - mean_b) / pooled std
    p: float  # two-sided permutation p-value of the mean difference


def gait_dynamics(runs: list[dict], gaits: tuple[str, str]) -> dict[str, list[dict]]:
    """The dynamics of each forward-goal trial led by one of `gaits`, by gait."""
    by_gait: dict[str, list[dict]] = {g: [] for g in gaits}
    for run in runs:
        if run.get("model") is not None:
            continue
        for result in run["results"]:
            if forward_leads(result) is None:
                continue
            for trial in result["per_trial"]:
                lead = dominant_gait(trial["gait_share"])
                if lead in by_gait and "dynamics" in trial:
                    by_gait[lead].append(trial["dynamics"])
    return by_gait


def contrast(a: list[dict], b: list[dict], seed: int = 0) -> list[Contrast]:
    """Per parameter that varies: means of `a` and `b`, standardized difference, permutation p."""
    rng = np.random.default_rng(seed)
    out = []
    for name in a[0]:
        x = np.array([t[name] for t in a])
        y = np.array([t[name] for t in b])
        pooled = np.concatenate([x, y])
        sd = pooled.std()
        if sd == 0:
            continue
        observed = abs(x.mean() - y.mean())
        hits = 0
        for _ in range(PERMUTATIONS):
            perm = rng.permutation(pooled)
            hits += abs(perm[: len(x)].mean() - perm[len(x) :].mean()) >= observed
        p = (hits + 1) / (PERMUTATIONS + 1)
        out.append(
            Contrast(name, float(x.mean()), float(y.mean()), float(x.mean() - y.mean()) / sd, p)
        )
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json", nargs="+", type=Path)
    parser.add_argument("--gaits", default="pace,trot", help="the two dominant gaits to compare")
    args = parser.parse_args()
    first, second = args.gaits.split(",")
    by_gait = gait_dynamics([json.loads(p.read_text()) for p in args.json], (first, second))
    print(
        f"forward trials with recorded dynamics: {first} {len(by_gait[first])}, {second} {len(by_gait[second])}"
    )
    print(f"| parameter | {first} mean | {second} mean | d | p |")
    print("|---|---|---|---|---|")
    for c in contrast(by_gait[first], by_gait[second]):
        print(f"| {c.parameter} | {c.mean_a:.3f} | {c.mean_b:.3f} | {c.d:+.2f} | {c.p:.2f} |")
