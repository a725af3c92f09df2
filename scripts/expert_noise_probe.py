"""How much action noise the experts survive: the range behind `collect --action-noise`.

    .venv/bin/python scripts/expert_noise_probe.py 0.08 trot,pace

Eight 8-s episodes per expert on randomized dynamics (seeded), alternating a 0.6 m/s straight
goal and a 0.3 m/s, 0.3 rad/s turn, with the given stationary std (rad) on the applied targets;
prints the falls.
"""

from __future__ import annotations

import argparse

import numpy as np

from protocol import go1
from sim.env import EnvConfig, Go1Env
from sim.experts import EXPERTS
from sim.randomization import DynamicsRanges, sample_dynamics


def falls(expert: str, std: float, episodes: int = 8, ticks: int = 400) -> int:
    env, rng, fallen = Go1Env(EnvConfig()), np.random.default_rng(0), 0
    h = go1.DEFAULT_GOAL["height"]
    for k in range(episodes):
        dyn = sample_dynamics(rng, DynamicsRanges()).replace(action_noise_std=std)
        env.reset(seed=k, dynamics=dyn)
        policy = EXPERTS[expert]()
        policy.reset(env.truth())
        goal = np.array([0.6, 0.0, h]) if k % 2 else np.array([0.3, 0.3, h])
        for _ in range(ticks):
            if env.step(policy.act(env.truth(), goal)).fallen:
                fallen += 1
                break
    return fallen


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("std", type=float, help="rad, stationary std of the target noise")
    p.add_argument("experts", help="comma list, e.g. trot,pace")
    args = p.parse_args()
    for name in args.experts.split(","):
        print(f"{name}: {falls(name, args.std)} of 8 episodes fell at std {args.std} rad")


if __name__ == "__main__":
    main()
