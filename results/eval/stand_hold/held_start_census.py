"""First plans from a robot held still on the stand, against the padded start history.

    OMP_NUM_THREADS=1 .venv/bin/python results/eval/stand_hold/held_start_census.py \
        checkpoint:checkpoints/go1_multiskill.onnx --hold 3 --json results/eval/stand_hold/held_start_census.json

Why the four-gait policy restarts in pronk after the stand hold (32 of 45 restarts; 8 of 39 without
the hold) while it seldom starts in pronk from a reset: the census's start windows (sim.evaluation.
modes, goals 0.3 and 0.5 m/s, 6 resets each, 30 draws) are sampled three ways on the same reset and
dynamics, and each draw is classed by its nearest expert start plan: `padded` (the census's own
window: token 0 repeated, every token with the moving goal), `held` (the robot held on the stand
pose for HOLD s after the reset, its history's tokens carrying the stop goal and the newest the
moving goal, as after the stand hold) and `held_moving_goals` (the same states and actions, every
token with the moving goal). The expert references are their plans from the reset, which the held
robot is still standing on.
"""

import argparse
import json

import numpy as np

from diffuseloco_cli.wiring import register_components
from sim.env import STAND_ACTION, EnvConfig, Go1Env
from sim.evaluation.modes import (
    CENSUS_SEED_BASE,
    ModeCensusConfig,
    Window,
    build_windows,
    classify_draws,
    plan_distances,
    reference_separation,
    sample_plans,
)
from sim.evaluation.policies import resolve_policy
from sim.evaluation.suites import EVAL_RANGES, STOP_GOAL
from sim.history import ProprioHistory
from sim.randomization import sample_dynamics

EXPERTS = ("trot", "pace", "bound", "pronk")
GOALS = ((0.3, 0.0, 0.27), (0.5, 0.0, 0.27))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy")
    parser.add_argument("--hold", type=float, default=3.0, help="s held on the stand pose")
    parser.add_argument("--json", default="")
    args = parser.parse_args()
    register_components()
    policy = resolve_policy(args.policy)
    cfg = ModeCensusConfig(experts=EXPERTS, goals=GOALS, resets=6, draws=30)
    env = Go1Env(EnvConfig())
    windows = build_windows(env, cfg, policy.history, policy.horizon)
    counts = {k: np.zeros(len(EXPERTS), int) for k in ("padded", "held", "held_moving_goals")}
    for w in (w for w in windows if w.kind == "start"):
        # The census's own reset seed and dynamics for this window (modes.build_windows).
        seed = CENSUS_SEED_BASE + cfg.seed * 100_000 + GOALS.index(w.goal) * 1_000 + w.reset
        dynamics = sample_dynamics(
            np.random.default_rng(np.random.SeedSequence((seed,))), EVAL_RANGES
        )
        obs = env.reset(seed=seed, dynamics=dynamics)
        buf = ProprioHistory(policy.history)
        prev = None
        for _ in range(round(args.hold * 50)):
            buf.push(obs.state, prev, np.asarray(STOP_GOAL))
            obs = env.step(STAND_ACTION)
            prev = STAND_ACTION
        buf.push(obs.state, prev, np.asarray(w.goal))
        states, actions, goals = buf.arrays()
        moving = np.broadcast_to(np.asarray(w.goal, dtype=goals.dtype), goals.shape).copy()
        refs = np.stack([w.references[e] for e in EXPERTS])
        separation = reference_separation(refs)
        for kind, history in (
            ("padded", w.history),
            ("held", (states, actions, goals)),
            ("held_moving_goals", (states, actions, moving)),
        ):
            policy.reset(seed)
            window = Window("start", w.goal, w.reset, None, 0, history, w.references)
            plans = sample_plans(policy, window, cfg.draws)
            nearest, _ = classify_draws(plan_distances(plans, refs), separation, cfg.near_fraction)
            counts[kind] += np.bincount(nearest, minlength=len(EXPERTS))
    report = {
        "policy": args.policy,
        "hold_s": args.hold,
        "goals": GOALS,
        "resets": cfg.resets,
        "draws": cfg.draws,
        "nearest_share": {
            k: dict(zip(EXPERTS, (v / v.sum()).round(3).tolist(), strict=True))
            for k, v in counts.items()
        },
    }
    for kind, shares in report["nearest_share"].items():
        print(f"{kind:18s}", "  ".join(f"{e} {s:.3f}" for e, s in shares.items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)


if __name__ == "__main__":
    main()
