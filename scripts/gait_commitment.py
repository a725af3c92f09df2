"""When does a trial settle on its gait? The gait of each early window against the trial's gait.

    .venv/bin/python scripts/gait_commitment.py checkpoint:checkpoints/go1_walk.onnx \
        --goal 0.7,0,0.27 --trials 40 --seed 3 --json out.json

Runs the trials `diffuseloco eval --policy SPEC --goal G --trials N --seed S` runs (the same
dynamics draws, trial seeds and sampling noise, so the same trials), and classifies the feet's
gait in 1-s windows every 0.5 s over the first 3 s, which the eval's gait shares leave out (they
count the steady part, from 3 s), beside each trial's dominant gait after 3 s. If the trials
that end in trot often began in pace, the trot bias arises in closed loop after the start, not in
the first plans (the census); if they began in trot, the first steps decide it.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from diffuseloco_cli.wiring import register_components
from sim.evaluation.cli import make_env
from sim.evaluation.metrics import dominant_gait, gait_share, window_gaits
from sim.evaluation.policies import resolve_policy
from sim.evaluation.rollout import rollout
from sim.evaluation.suites import trial_dynamics, trial_seed

EARLY_END = 3.0  # s: where the eval's gait shares start
WINDOW = 1.0  # s
HOP = 0.5  # s


def early_gaits(time: np.ndarray, contacts: np.ndarray) -> list[str]:
    """The gait of each `WINDOW`-s window starting every `HOP` s that ends by `EARLY_END`."""
    windows = round((EARLY_END - WINDOW) / HOP) + 1
    return window_gaits(time, contacts, WINDOW, HOP)[:windows]


def commitment(trials: list[dict]) -> dict:
    """How many trials' early windows all show their dominant gait, and, per dominant gait, the
    other gaits their early windows showed."""
    settled = sum(all(g in (t["dominant"], "stand") for g in t["early"]) for t in trials)
    came_from: dict[str, Counter] = {}
    for t in trials:
        others = {g for g in t["early"] if g not in (t["dominant"], "stand")}
        came_from.setdefault(t["dominant"], Counter()).update(others or {"none": 1})
    return {
        "trials": len(trials),
        "settled_from_the_start": settled,
        "dominant": dict(Counter(t["dominant"] for t in trials)),
        "early_other_gaits_by_dominant": {k: dict(v) for k, v in came_from.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", help="checkpoint:PATH or expert:NAME, as for eval")
    parser.add_argument("--goal", default="0.7,0,0.27", help="vx,yaw_rate,height")
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    goal = np.array([float(x) for x in args.goal.split(",")])
    register_components()  # the `checkpoint:` policy kind, as the CLI registers it
    env = make_env("")
    policy = resolve_policy(args.policy)
    trials = []
    for k in range(args.trials):
        # Goal index 0: what `eval --goal` runs.
        dyn, env_seed = trial_dynamics(args.seed, 0, k), trial_seed(args.seed, 0, k)
        trial = rollout(env, policy, goal, dyn, seed=env_seed, max_time=args.duration)
        row = {"fell": trial.fell, "early": early_gaits(trial.time, trial.contacts)}
        row["dominant"] = dominant_gait(gait_share(trial.time, trial.contacts))
        trials.append(row)
        print(f"trial {k:2d}: {' '.join(row['early']):40s} -> {row['dominant']}", flush=True)
    summary = commitment(trials)
    print(json.dumps(summary, indent=2))
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "args": vars(args) | {"json": str(args.json)},
                    "summary": summary,
                    "trials": trials,
                },
                indent=2,
            )
        )


if __name__ == "__main__":
    main()
