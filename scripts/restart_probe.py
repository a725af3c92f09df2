"""Does a restart fall because the stop before it had not settled? The same trials, two stop lengths.

    .venv/bin/python scripts/restart_probe.py checkpoint:checkpoints/go1_multiskill.onnx \
        --stops 2,4 --trials 20 --seed 3 --json out.json

Each trial walks at `--vx` for 5 s, stops for T s and walks again for `--after` s. Trial k runs the
dynamics, env seed and sampling noise of the `transitions` suite's stop_and_go trial k on the same
eval seed (schedule index 0), so with T = 2 its first 7 s are that suite trial's first walk, stop and
restart. Per trial and stop length: the gait of the walk before the stop, how much the robot still
moved in the stop's last 0.5 s (mean |vx|), whether it fell after the restart and when, and the gait
it resumed in. If the falls after one gait's stops go away when the stop is longer, the robot was
restarted before it had come to rest.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from diffuseloco_cli.wiring import register_components
from sim.evaluation.cli import make_env
from sim.evaluation.metrics import classify_gait
from sim.evaluation.policies import resolve_policy
from sim.evaluation.rollout import rollout, stand_hold_for
from sim.evaluation.suites import (
    DEFAULT_HEIGHT,
    STOP_GOAL,
    GoalSchedule,
    schedule_trial_dynamics,
    schedule_trial_seed,
)

WALK = 5.0  # s before the stop, as in stop_and_go_0.5
TAIL = 0.5  # s: the end of the stop whose motion is measured
SETTLE = 1.5  # s into a walk before its gait is read (the transitions suite's settle)


def restart_schedule(stop: float, vx: float, after: float) -> GoalSchedule:
    walk = (vx, 0.0, DEFAULT_HEIGHT)
    return GoalSchedule(f"restart_stop{stop:g}", ((WALK, walk), (stop, STOP_GOAL), (after, walk)))


def restart_row(
    time: np.ndarray, vx: np.ndarray, contacts: np.ndarray, fallen: np.ndarray, stop: float
) -> dict:
    """What one trial did around its restart at `WALK + stop` s."""
    restart = WALK + stop
    before = (time > SETTLE) & (time <= WALK)
    tail = (time > restart - TAIL) & (time <= restart)
    after = time > restart + SETTLE
    fall_times = time[fallen]
    fell_before = bool(fall_times.size) and float(fall_times[0]) <= restart
    return {
        "gait_before": classify_gait(contacts[before]) if before.any() else None,
        "stop_tail_abs_vx": float(np.mean(np.abs(vx[tail]))) if tail.any() else None,
        "fell_before_restart": fell_before,
        "fell_after_restart_s": (
            None if fell_before or not fall_times.size else float(fall_times[0]) - restart
        ),
        "gait_after": classify_gait(contacts[after])
        if after.any() and not fall_times.size
        else None,
    }


def summarize(rows: list[dict]) -> dict:
    """Restarts and falls after them, by the gait walked before the stop."""
    counted = [r for r in rows if not r["fell_before_restart"] and r["gait_before"]]
    restarts = Counter(r["gait_before"] for r in counted)
    falls = Counter(r["gait_before"] for r in counted if r["fell_after_restart_s"] is not None)
    tails: dict[str, list[float]] = {}
    for r in counted:
        tails.setdefault(r["gait_before"], []).append(r["stop_tail_abs_vx"])
    return {
        "restarts": dict(restarts),
        "falls_after_restart": dict(falls),
        "fell_before_restart": sum(r["fell_before_restart"] for r in rows),
        "median_stop_tail_abs_vx": {g: float(np.median(v)) for g, v in tails.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", help="checkpoint:PATH or expert:NAME, as for eval")
    parser.add_argument("--stops", default="2,4", help="comma list of stop lengths, s")
    parser.add_argument("--vx", type=float, default=0.5)
    parser.add_argument("--after", type=float, default=4.0, help="s of walking after the restart")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--stand-after",
        type=float,
        default=0.0,
        help="s of stop goal after which the robot holds its stand (sim.stand_hold); 0: off",
    )
    parser.add_argument(
        "--reentry-ticks",
        type=int,
        default=None,
        help="ticks the hold blends into the policy's actions on release (default: the hold's)",
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    stops = [float(s) for s in args.stops.split(",")]
    register_components()  # the `checkpoint:` policy kind, as the CLI registers it
    env = make_env("")
    policy = resolve_policy(args.policy)
    reentry = {} if args.reentry_ticks is None else {"reentry_ticks": args.reentry_ticks}
    stand = stand_hold_for(policy, args.stand_after, env, **reentry)
    rows: dict[str, list[dict]] = {f"{s:g}": [] for s in stops}
    for k in range(args.trials):
        for stop in stops:
            schedule = restart_schedule(stop, args.vx, args.after)
            dyn, env_seed = (
                schedule_trial_dynamics(args.seed, 0, k),
                schedule_trial_seed(args.seed, 0, k),
            )
            trial = rollout(env, policy, schedule, dyn, seed=env_seed, stand_hold=stand)
            row = restart_row(trial.time, trial.vx, trial.contacts, trial.fallen, stop)
            rows[f"{stop:g}"].append(row)
            print(f"trial {k:2d} stop {stop:g} s: {json.dumps(row)}", flush=True)
    summary = {stop: summarize(r) for stop, r in rows.items()}
    print(json.dumps(summary, indent=2))
    if args.json:
        payload = {
            "args": vars(args) | {"json": str(args.json)},
            "summary": summary,
            "trials": rows,
        }
        args.json.write_text(json.dumps(payload, indent=2))


if __name__ == "__main__":
    main()
