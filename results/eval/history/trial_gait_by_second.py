"""Replay paper-suite trials of a checkpoint (per-trial noise keying, so the same draws as `eval`)
and print each second's mean yaw rate, forward speed, stance share, and the eval's own gait label
and per-gait scores for that window (`sim.evaluation.metrics.classify_gait` / `gait_scores`).

    .venv/bin/python results/eval/history/trial_gait_by_second.py checkpoints/go1_walk.onnx 3 \
        turn_right_0.3 4 3
"""

from __future__ import annotations

import argparse

import numpy as np

from server.engine_policy import EnginePolicy
from sim.evaluation.cli import make_env
from sim.evaluation.metrics import classify_gait, gait_scores
from sim.evaluation.rollout import rollout
from sim.evaluation.suites import SUITES, trial_dynamics, trial_seed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("seed", type=int, help="the eval seed")
    parser.add_argument("goal", help="a paper-suite goal name")
    parser.add_argument("trials", type=int, nargs="+")
    args = parser.parse_args()
    env = make_env("")
    policy = EnginePolicy.from_path(args.checkpoint)
    gi = [g.name for g in SUITES["paper"]].index(args.goal)
    goal = np.array(SUITES["paper"][gi].goal)
    for k in args.trials:
        dyn = trial_dynamics(args.seed, gi, k)
        t = rollout(env, policy, goal, dyn, seed=trial_seed(args.seed, gi, k))
        steady = t.time >= 3.0
        after = (  # a trial that falls within 3 s has no steady part to average
            f"after 3 s yaw rate {t.yaw_rate[steady].mean():+.3f} rad/s, vx {t.vx[steady].mean():.3f} m/s"
            if steady.any()
            else "no steady part (ended before 3 s)"
        )
        print(
            f"trial {k}: {t.duration:.2f} s, fell {t.fell}, {after}; "
            f"friction {dyn.friction:.2f}, payload {dyn.payload:.2f} kg"
        )
        for s in range(int(t.duration)):
            window = (t.time >= s) & (t.time < s + 1)
            c = t.contacts[window]
            scores = " ".join(f"{g} {v:+.2f}" for g, v in gait_scores(c).items())
            print(
                f"  {s:2d}-{s + 1:2d} s  yaw {t.yaw_rate[window].mean():+.3f}  "
                f"vx {t.vx[window].mean():.2f}  stance {c.mean():.2f}  "
                f"{classify_gait(c):5s}  {scores}"
            )


if __name__ == "__main__":
    main()
