"""The heading hold in the product's robot loop: `RobotClient` (lockstep) against a real server.

    OMP_NUM_THREADS=1 .venv/bin/python results/eval/heading_hold/robot_client_check.py \
        checkpoints/go1_walk.onnx [--model sim/assets/go1_variant_damped_soft.xml]

Runs episodes of the turn goal 0.3 m/s, +0.3 rad/s with the robot's heading gain 0 and 1 on the
same seeds and prints each episode's mean world yaw rate after 3 s (from the robot's own gyro and
gravity readings, as the hold measures it) and the episode's falls. On the project's own
description the dynamics are randomized per episode as `diffuseloco robot --randomize` draws them;
with `--model` they are that description's nominal ones, as the README's figures were measured, so
the episodes differ by the seed and the policy's noise draws only. (Randomizing there would now
draw gains, payload and friction but keep the description's joint and contact values: the
simulator, `sim.env.Go1Env.reset`, owns that rule.)
"""

from __future__ import annotations

import argparse
import secrets
import tempfile
from pathlib import Path

import numpy as np

from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from server.process import ServerProcess
from sim.env import EnvConfig, Go1Env
from sim.heading_hold import world_yaw_rate

GOAL = (0.3, 0.3, 0.27)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--model", default="", help="another Go1 MJCF for the robot's simulator")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=12.0)
    args = parser.parse_args()
    env_config = EnvConfig(model_path=args.model) if args.model else EnvConfig()
    with tempfile.TemporaryDirectory(prefix="diffuseloco-hold-") as ckpt_dir:
        server = ServerProcess.loopback(Path(args.checkpoint), ckpt_dir, secrets.token_urlsafe(24))
        server.start(ready_timeout=120.0)
        try:
            dt = env_config.control_dt
            ticks = round(args.seconds / dt)
            for gain in (0.0, 1.0):
                # One client per gain: its episodes continue one request sequence, so each draws
                # its own policy noise (the server keys the noise by robot id and request seq).
                config = RobotClientConfig(
                    robot_id="go1",
                    zenoh=ZenohConfig(mode="peer", connect=(server.zenoh_listen,)),
                    lockstep=True,
                    default_goal=GOAL,
                    seed=100,
                    randomize=not args.model,
                    episode_ticks=ticks,
                    heading_gain=gain,
                    stand_after=0.0,  # as run: before the stand hold was the robot's default
                    publish=False,
                )
                with RobotClient(config, env=Go1Env(env_config)) as client:
                    summary = client.run(ticks=args.episodes * ticks)
                means = []
                for episode in range(args.episodes):
                    steady = [
                        world_yaw_rate(r.state)
                        for r in summary.records
                        if r.episode == episode and r.tick * dt > 3.0
                    ]
                    means.append(float(np.mean(steady)))
                    print(f"gain {gain}: episode {episode}: mean yaw {means[-1]:.3f} rad/s")
                err = 100 * np.mean(np.abs(np.array(means) - GOAL[1])) / GOAL[1]
                print(
                    f"gain {gain}: mean |yaw error| {err:.1f} % over {len(means)} episodes "
                    f"for {GOAL[1]} rad/s, falls {summary.falls}"
                )
        finally:
            server.stop()


if __name__ == "__main__":
    main()
