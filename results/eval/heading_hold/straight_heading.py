"""Question 18's unmeasured part: how far the robot turns during a whole straight segment that follows a turn,
first 1.5 s included (the segment metrics leave it out), with the robot's default heading hold and without.

    .venv/bin/python results/eval/heading_hold/straight_heading.py > results/eval/heading_hold/straight_heading.txt

Replays goal_changes.sh's trials (same schedules, eval seeds 0-2, trials 0-4, dynamics and noise keys, stand hold
after 1 s) and integrates the trunk's yaw rate over each straight after a turn: the heading it turned there
(degrees; a straight asks for none). Prints the mean |heading turned| over the whole segment and over its first
1.5 s, per checkpoint and heading gain.
"""

from __future__ import annotations

import numpy as np
from goal_changes_summary import is_straight, is_turn  # this folder: one meaning of both

from server.engine_policy import EnginePolicy
from sim.evaluation.cli import make_env
from sim.evaluation.rollout import heading_hold_for, rollout, stand_hold_for
from sim.evaluation.suites import SCHEDULES, schedule_trial_dynamics, schedule_trial_seed
from sim.evaluation.transitions import SETTLE


def straight_headings(trial, schedule) -> list[tuple[float, float]]:
    """(whole segment, first SETTLE s) heading turned, degrees, for each straight after a turn."""
    dt = float(np.median(np.diff(trial.time)))
    out = []
    segments = list(zip(schedule.boundaries(), schedule.segments, strict=True))
    for ((start, end), (_, goal)), (_, (_, before)) in zip(segments[1:], segments, strict=False):
        if not (is_straight(goal[0], goal[1]) and is_turn(before[0], before[1])):
            continue
        whole = (trial.time > start) & (trial.time <= end)
        early = whole & (trial.time <= start + SETTLE)
        if trial.fallen[trial.time <= end].any() or not whole.any():
            continue
        out.append(tuple(float(np.degrees(trial.yaw_rate[s].sum() * dt)) for s in (whole, early)))
    return out


def main() -> None:
    env = make_env("")
    schedules = SCHEDULES["goal_changes"]
    print(
        "| checkpoint | heading gain | straights after a turn | mean abs heading turned, whole (deg) "
        "| mean abs heading turned, first 1.5 s (deg) |"
    )
    print("|---|---|---|---|---|")
    for name in ("go1_walk", "go1_multiskill"):
        policy = EnginePolicy.from_path(f"checkpoints/{name}.onnx")
        for gain in (1.0, 0.0):
            hold = heading_hold_for(policy, gain, env.config.control_dt)
            stand = stand_hold_for(policy, 1.0, env)
            rows = []
            for seed in (0, 1, 2):
                for si, schedule in enumerate(schedules):
                    for k in range(5):
                        trial = rollout(
                            env,
                            policy,
                            schedule,
                            schedule_trial_dynamics(seed, si, k),
                            seed=schedule_trial_seed(seed, si, k),
                            heading_hold=hold,
                            stand_hold=stand,
                        )
                        rows += straight_headings(trial, schedule)
            whole, early = np.abs(np.array(rows)).mean(axis=0)
            print(f"| `{name}` | {gain:g} | {len(rows)} | {whole:.1f} | {early:.1f} |", flush=True)


if __name__ == "__main__":
    main()
