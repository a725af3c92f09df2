"""Named goal suites and per-trial dynamics for evaluation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.randomization import Dynamics, DynamicsRanges, sample_dynamics

DEFAULT_HEIGHT = 0.27  # m


@dataclass(frozen=True)
class SuiteGoal:
    name: str
    goal: tuple[float, float, float]  # vx m/s, yaw_rate rad/s, height m


SUITES: dict[str, tuple[SuiteGoal, ...]] = {
    # Paper "Evaluation": forward walking and turning at 0.3 m/s.
    "paper": (
        SuiteGoal("forward_0.3", (0.3, 0.0, DEFAULT_HEIGHT)),
        SuiteGoal("forward_0.5", (0.5, 0.0, DEFAULT_HEIGHT)),
        SuiteGoal("forward_0.7", (0.7, 0.0, DEFAULT_HEIGHT)),
        SuiteGoal("turn_left_0.3", (0.3, 0.3, DEFAULT_HEIGHT)),
        SuiteGoal("turn_right_0.3", (0.3, -0.3, DEFAULT_HEIGHT)),
    ),
    "smoke": (SuiteGoal("forward_0.5", (0.5, 0.0, DEFAULT_HEIGHT)),),
}

# Evaluation draws gains, payload and friction like the dataset, but no kicks unless asked.
EVAL_RANGES = DynamicsRanges(kick_probability=0.0)
PUSH_INTERVAL = 3.0  # s
PUSH_SPEED = 0.3  # m/s


def trial_dynamics(
    seed: int,
    goal_index: int,
    trial: int,
    nominal: bool = False,
    friction: float | None = None,
    payload: float | None = None,
    push: bool = False,
) -> Dynamics:
    """Each trial's own dynamics, reproducible from (seed, goal index, trial)."""
    if nominal:
        dyn = Dynamics.nominal()
    else:
        rng = np.random.default_rng(np.random.SeedSequence((seed, goal_index, trial)))
        dyn = sample_dynamics(rng, EVAL_RANGES)
    changes: dict[str, float] = {}
    if friction is not None:
        changes["friction"] = friction
    if payload is not None:
        changes["payload"] = payload
    if push:
        changes.update(kick_interval=PUSH_INTERVAL, kick_speed=PUSH_SPEED)
    return dyn.replace(**changes) if changes else dyn
