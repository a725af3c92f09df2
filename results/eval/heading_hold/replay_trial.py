"""Replay one trial of an eval JSON with and without the heading hold, on the same noise draws.

    .venv/bin/python results/eval/heading_hold/replay_trial.py \
        results/eval/heading_hold/go1_walk_variant_seed0.json forward_0.7 9 [--checkpoint ONNX]

Each trial's noise follows from its own seed (docs/results.md, "Sampling noise per trial": the
policy's reset with the trial seed restarts its stream), so one trial replays alone; files written
before that keying counted calls across the whole run and no longer replay draw for draw. Prints
whether the trial falls, and when, with the hold off and on: a fall before the hold's settle time
is the policy's own. Paper-suite and goal-schedule (`--suite transitions`) runs, in process; GOAL
is a goal's or a schedule's name.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from server.engine import checkpoint_id_of
from server.engine_policy import EnginePolicy
from sim.evaluation.cli import make_env
from sim.evaluation.rollout import heading_hold_for, rollout
from sim.evaluation.suites import (
    SCHEDULES,
    SUITES,
    schedule_trial_dynamics,
    schedule_trial_seed,
    trial_dynamics,
    trial_seed,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("json")
    parser.add_argument("goal", help="goal name, e.g. forward_0.7")
    parser.add_argument("trial", type=int)
    parser.add_argument(
        "--checkpoint", default="", help="the ONNX the run measured, if no longer at its path"
    )
    args = parser.parse_args()
    run = json.loads(Path(args.json).read_text())
    if run["suite"] not in ("paper", "transitions") or run["via"] != "inprocess":
        raise SystemExit("only in-process paper-suite and transitions runs can be replayed")
    names = [r["name"] for r in run["results"]]
    gi = names.index(args.goal)
    env = make_env(run["model"] or "")
    control_dt = env.config.control_dt
    recorded = run["results"][gi]["per_trial"][args.trial]
    print(f"recorded: fell {recorded['fell']} at {recorded['duration_s']:.2f} s")
    path = args.checkpoint or run["policy"].removeprefix("checkpoint:")
    recorded_id = run.get("checkpoint_id")  # older files lack it: then the path is trusted
    if recorded_id and checkpoint_id_of(Path(path).read_bytes()) != recorded_id:
        raise SystemExit(f"{path} is not the checkpoint {recorded_id} that this run measured")
    for gain in (0.0, run.get("heading_gain") or 1.0):
        policy = EnginePolicy.from_path(path)  # rollout resets it with the trial's seed
        if run["suite"] == "paper":
            goal = np.array(SUITES["paper"][gi].goal)
            dyn = trial_dynamics(run["seed"], gi, args.trial)
            env_seed = trial_seed(run["seed"], gi, args.trial)
        else:
            goal = SCHEDULES["transitions"][gi]
            dyn = schedule_trial_dynamics(run["seed"], gi, args.trial)
            env_seed = schedule_trial_seed(run["seed"], gi, args.trial)
        trial = rollout(
            env,
            policy,
            goal,
            dyn,
            seed=env_seed,
            heading_hold=heading_hold_for(policy, gain, control_dt),
        )
        print(f"heading gain {gain}: fell {trial.fell}, {trial.duration:.2f} s")


if __name__ == "__main__":
    main()
