"""Which of a falling paper-suite trial's drawn dynamics does the fall need? Replays the trial on its own
noise draws (per-trial keying) as drawn, then once per parameter that differs from the nominal robot
with that one parameter set back to nominal, and prints whether each replay falls and when.

    .venv/bin/python results/eval/history/multiskill_d128_probe/start_fall_factors.py \
        results/eval/history/multiskill_h16_8m_d128_s1.onnx 5 forward_0.5 6
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from server.engine_policy import EnginePolicy
from sim.evaluation.cli import make_env
from sim.evaluation.rollout import rollout
from sim.evaluation.suites import SUITES, trial_dynamics, trial_seed
from sim.randomization import Dynamics


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("seed", type=int, help="the eval seed")
    parser.add_argument("goal", help="a paper-suite goal name")
    parser.add_argument("trial", type=int)
    args = parser.parse_args()
    env = make_env("")
    policy = EnginePolicy.from_path(args.checkpoint)
    gi = [g.name for g in SUITES["paper"]].index(args.goal)
    goal = np.array(SUITES["paper"][gi].goal)
    drawn = trial_dynamics(args.seed, gi, args.trial)
    nominal = Dynamics.nominal()
    cases = {"as drawn": drawn}
    for field in dataclasses.fields(Dynamics):
        value, base = getattr(drawn, field.name), getattr(nominal, field.name)
        if value != base:
            cases[f"{field.name} {value:.3g} -> {base:.3g}"] = drawn.replace(**{field.name: base})
    for name, dyn in cases.items():
        t = rollout(env, policy, goal, dyn, seed=trial_seed(args.seed, gi, args.trial))
        print(f"{name:45s} fell {t.fell!s:5s} at {t.duration:5.2f} s")


if __name__ == "__main__":
    main()
