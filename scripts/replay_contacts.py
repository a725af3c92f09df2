"""Replay paper-suite trials of a checkpoint and print their per-tick foot contacts.

    .venv/bin/python scripts/replay_contacts.py CHECKPOINT.onnx SEED GOAL:TRIAL[,GOAL:TRIAL...]

GOAL is the index of the paper-suite goal, TRIAL the trial k, so each replay draws the dynamics of
`diffuseloco eval --suite paper --seed SEED`'s trial. The sampling noise is drawn anew, so a
replay is a trial of the same robot, not a copy of the evaluated one. Each tick prints the legs off the
ground (A = FR, B = FL, C = RR, D = RL; '.' = in contact): the first 75 ticks, and the last 25 of a fall.
It is how the four-gait falls were read (docs/results.md, "Four gaits: why a longer history").
"""

from __future__ import annotations

import argparse

import numpy as np

from server.engine_policy import resolve_checkpoint
from sim.evaluation.cli import make_env
from sim.evaluation.rollout import rollout
from sim.evaluation.suites import SUITES, trial_dynamics, trial_seed

LEG_LETTERS = ("A", "B", "C", "D")  # FR, FL, RR, RL


def swing_pattern(contacts: np.ndarray) -> str:
    """'A..D' for FR and RL off the ground."""
    return "".join(
        name if not down else "." for name, down in zip(LEG_LETTERS, contacts, strict=True)
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("seed", type=int)
    parser.add_argument("trials", help="GOAL:TRIAL[,GOAL:TRIAL...], e.g. 2:0,2:4")
    parser.add_argument("--duration", type=float, default=6.0, help="s per replay")
    args = parser.parse_args(argv)
    env = make_env("")
    policy = resolve_checkpoint(args.checkpoint)
    goals = SUITES["paper"]
    for item in args.trials.split(","):
        gi, k = (int(x) for x in item.split(":"))
        suite_goal = goals[gi]
        dynamics = trial_dynamics(args.seed, gi, k, False, None, None, False)
        seed = trial_seed(args.seed, gi, k)
        trial = rollout(env, policy, np.array(suite_goal.goal), dynamics, seed, args.duration)
        ticks = [swing_pattern(c) for c in trial.contacts]
        print(f"{suite_goal.name} trial {k}: fell={trial.fell} after {trial.duration:.2f} s")
        print("  first 75:", " ".join(ticks[:75]))
        if trial.fell:
            print("  last 25: ", " ".join(ticks[-25:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
