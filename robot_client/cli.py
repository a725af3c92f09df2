"""`diffuseloco robot`, `diffuseloco record` and `diffuseloco demo`: the robot side's subcommands.

    diffuseloco robot --robot-id go1 --zenoh-connect tcp/127.0.0.1:7447            # real time
    diffuseloco robot --robot-id go1 --lockstep --duration 20 --seed 3 --json out.json
    diffuseloco record --out data/recorded.zarr --duration 60 --zenoh-connect tcp/127.0.0.1:7447
    diffuseloco demo                                   # server + control surface + one robot

Every flag also reads an environment variable `DIFFUSELOCO_<FLAG>` (compose sets them) and a key
of a `--config-file` (flags win, then the environment); the settings are declared once, in
robot_client.config.RobotSettings / RecordSettings and robot_client.demo.DemoConfig. Heavy imports
(mujoco, zenoh, zarr) happen inside the command functions.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from typing import Any

from protocol.settings import add_arguments, from_args
from robot_client.config import RecordSettings, RobotSettings
from robot_client.demo import DemoConfig


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM, so loops end cleanly and still report."""
    stop = threading.Event()

    def handler(_signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def _rerun_missing(target: str, command: str) -> bool:
    """True (after saying how to install it) when `--rerun` is asked for without the extra."""
    if not target:
        return False
    from sim.rerun_log import require_rerun

    try:
        require_rerun()
    except RuntimeError as exc:
        print(f"diffuseloco {command}: {exc}", file=sys.stderr)
        return True
    return False


def _robot(args: argparse.Namespace) -> int:
    settings: RobotSettings = from_args(args)
    if _rerun_missing(settings.rerun, "robot"):
        return 2
    if settings.video:
        from sim.evaluation.video import prepare_gl

        prepare_gl()
    import zenoh

    from robot_client.loop import RobotClient

    config = settings.client_config()
    stop = stop_on_signals()
    try:
        client = RobotClient(config, stop=stop)
    except zenoh.ZError as exc:  # stopped while a client session still waited for its router
        print(f"diffuseloco robot: could not join the Zenoh network: {exc}", file=sys.stderr)
        return 1
    with client:
        print(
            f"robot {config.robot_id}: {'lockstep' if config.lockstep else 'real time'}"
            f" x{config.realtime_factor:g}, h={config.history} until the server names its own;"
            " Ctrl-C stops",
            flush=True,
        )
        summary = client.run(duration=settings.duration or None, stop=stop)
    print(summary.format())
    if settings.json_out:
        with open(settings.json_out, "w", encoding="utf-8") as fh:
            json.dump(summary.as_dict(), fh, indent=2)
    return 0


def _record(args: argparse.Namespace) -> int:
    from robot_client.recorder import record

    settings: RecordSettings = from_args(args)
    stop = stop_on_signals()
    print(f"recording every robot's state to {settings.out}; Ctrl-C stops and writes", flush=True)
    result = record(
        settings.zenoh(),
        settings.out,
        duration=settings.duration or None,
        prefix=settings.zenoh_prefix,
        stop=stop,
    )
    print(json.dumps(result, indent=2))
    return 0


def _demo(args: argparse.Namespace) -> int:
    from robot_client.demo import run_demo

    config: DemoConfig = from_args(args)
    if _rerun_missing(config.rerun, "demo"):
        return 2
    return run_demo(config)


def register(sub: Any) -> None:
    """Add `robot`, `record` and `demo` to the `diffuseloco` command line."""
    p = sub.add_parser(
        "robot",
        help="run one simulated Go1 driven by the policy server over Zenoh",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p, RobotSettings)
    p.set_defaults(func=_robot)

    r = sub.add_parser(
        "record", help="record robots' published states into a zarr training dataset"
    )
    add_arguments(r, RecordSettings)
    r.set_defaults(func=_record)

    d = sub.add_parser(
        "demo",
        help="one command: Zenoh on loopback, the server, the control surface and one walking robot",
    )
    add_arguments(d, DemoConfig)
    d.set_defaults(func=_demo)
