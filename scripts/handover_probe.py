"""Can an expert take over from a learned policy's first ticks? Falls and gaits after a handover.

    .venv/bin/python scripts/handover_probe.py checkpoints/go1_walk.onnx --ticks 0,20,50 --starts 15

Each start: eval seed 7's dynamics draw and reset for trial i of the first goal, the checkpoint
drives TICKS ticks toward GOAL through `sim.receding_horizon.RecedingHorizon` (as in
`diffuseloco collect --handover-policy`), then each expert takes over for 6 s; prints its falls,
the dominant gaits of the trials that stayed up, and the slowest forward speed of their first
0.5 s after the handover (median and lowest over the starts: how much the takeover brakes). TICKS 0
is the expert from the stand. `--takeover` picks how the expert takes over (`sim.collect.TAKEOVERS`,
as `collect --handover-takeover`), so that the ways can be compared on the same starts.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from server.engine_policy import EnginePolicy
from sim.collect import TAKEOVERS, hand_over
from sim.evaluation.cli import make_env
from sim.evaluation.metrics import dominant_gait, gait_share
from sim.evaluation.suites import trial_dynamics, trial_seed
from sim.experts import EXPERTS
from sim.receding_horizon import RecedingHorizon

EXPERT_TICKS = 300  # 6 s at 50 Hz
DIP_TICKS = 25  # 0.5 s: the window the slowest speed after the handover is read in
EVAL_SEED = 7


def handover_trial(
    env, policy, expert_name: str, goal: np.ndarray, ticks: int, i: int, takeover: str
) -> tuple[str, float]:
    """The dominant gait after the handover, or 'fell', and the slowest forward speed (m/s) of the
    first DIP_TICKS after it (NaN after a fall)."""
    obs = env.reset(seed=trial_seed(EVAL_SEED, 0, i), dynamics=trial_dynamics(EVAL_SEED, 0, i))
    policy.reset()
    driver, prev = RecedingHorizon(policy), None
    for _ in range(ticks):
        prev = driver.act(obs.state, prev, goal)
        obs = env.step(prev)
        if obs.fallen:
            return "fell", float("nan")
    expert = EXPERTS[expert_name]()
    hand_over(expert, env.truth(), takeover)
    time, contacts, vx = [], [], []
    for _ in range(EXPERT_TICKS):
        obs = env.step(expert.act(env.truth(), goal))
        if obs.fallen:
            return "fell", float("nan")
        time.append(obs.time)
        contacts.append(obs.foot_contacts)
        vx.append(obs.base_lin_vel_body[0])
    share = gait_share(np.array(time) - time[0], np.array(contacts, dtype=bool))
    return dominant_gait(share), float(np.min(vx[:DIP_TICKS]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--ticks", default="0,20,50", help="comma list of policy ticks")
    parser.add_argument("--starts", type=int, default=15)
    parser.add_argument("--experts", default="trot,pace")
    parser.add_argument("--goal", default="0.7,0,0.27")
    parser.add_argument("--takeover", choices=TAKEOVERS, default=TAKEOVERS[0])
    args = parser.parse_args()
    policy = EnginePolicy.from_path(args.checkpoint)
    env = make_env("")
    goal = np.array([float(x) for x in args.goal.split(",")])
    for ticks in (int(t) for t in args.ticks.split(",")):
        for name in args.experts.split(","):
            trials = [
                handover_trial(env, policy, name, goal, ticks, i, args.takeover)
                for i in range(args.starts)
            ]
            out = Counter(gait for gait, _ in trials)
            falls = out.pop("fell", 0)
            slowest = [v for gait, v in trials if gait != "fell"]
            dip = f", slowest in 0.5 s: median {np.median(slowest):.2f}, lowest {min(slowest):.2f} m/s"
            print(
                f"{ticks} policy ticks, then {name}: falls {falls}/{args.starts}, gaits {dict(out)}"
                + (dip if slowest else "")
            )


if __name__ == "__main__":
    main()
