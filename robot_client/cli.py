"""`diffuseloco robot`, `diffuseloco record` and `diffuseloco demo`: the robot side's subcommands.

    diffuseloco robot --robot-id go1 --zenoh-connect tcp/127.0.0.1:7447            # real time
    diffuseloco robot --robot-id go1 --lockstep --duration 20 --seed 3 --json out.json
    diffuseloco record --out data/recorded.zarr --duration 60 --zenoh-connect tcp/127.0.0.1:7447
    diffuseloco demo                                   # server + control surface + one robot

Every `robot` flag also reads an environment variable (compose sets them). Heavy imports (mujoco,
zenoh, zarr) happen inside the command functions.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import sys
import threading
from typing import Any

from protocol import go1
from protocol.session import add_zenoh_arguments, zenoh_config_from_args


def _env(name: str, default: str) -> str:
    """The option's default as a *string* from DIFFUSELOCO_<name>: argparse converts a string default
    with the option's `type` only when that command runs, so a bad value is a one-line usage error
    of that command (naming the option), never a traceback of every command."""
    return os.environ.get(f"DIFFUSELOCO_{name}", default)


def stop_on_signals() -> threading.Event:
    """An event set by SIGINT or SIGTERM, so loops end cleanly and still report."""
    stop = threading.Event()

    def handler(_signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def _resolve_robot_id(value: str) -> str:
    """`auto` names the robot after its host, so `docker compose --scale` gives distinct ids."""
    return socket.gethostname() if value == "auto" else value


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
    if _rerun_missing(args.rerun, "robot"):
        return 2
    if args.video:
        from sim.evaluation.video import prepare_gl

        prepare_gl()
    import zenoh

    from robot_client.config import RobotClientConfig
    from robot_client.loop import RobotClient

    try:
        config = RobotClientConfig(
            robot_id=_resolve_robot_id(args.robot_id),
            zenoh=zenoh_config_from_args(args),
            prefix=args.zenoh_prefix,
            lockstep=args.lockstep,
            realtime_factor=args.realtime_factor,
            reply_timeout=args.reply_timeout,
            startup_wait=args.startup_wait,
            history=args.history,
            default_goal=(0.0, 0.0, args.default_height),
            seed=args.seed,
            randomize=args.randomize,
            episode_ticks=args.episode_ticks or None,
            keep_records=False,
            video_path=args.video or None,
            rerun=args.rerun,
            trusted_servers=tuple(t for t in args.trusted_servers.split(",") if t.strip()),
        )
    except ValueError as exc:
        print(f"diffuseloco robot: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    try:
        client = RobotClient(config, stop=stop)
    except zenoh.ZError as exc:  # stopped while a client session still waited for its router
        print(f"diffuseloco robot: could not join the Zenoh network: {exc}", file=sys.stderr)
        return 1
    with client:
        print(
            f"robot {config.robot_id}: {'lockstep' if config.lockstep else 'real time'}"
            f" x{config.realtime_factor:g}, h={config.history}; Ctrl-C stops",
            flush=True,
        )
        summary = client.run(duration=args.duration or None, stop=stop)
    print(summary.format())
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(summary.as_dict(), fh, indent=2)
    return 0


def _record(args: argparse.Namespace) -> int:
    from robot_client.recorder import record

    stop = stop_on_signals()
    print(f"recording every robot's state to {args.out}; Ctrl-C stops and writes", flush=True)
    result = record(
        zenoh_config_from_args(args),
        args.out,
        duration=args.duration or None,
        prefix=args.zenoh_prefix,
        stop=stop,
    )
    print(json.dumps(result, indent=2))
    return 0


def _demo(args: argparse.Namespace) -> int:
    from robot_client.demo import DemoConfig, run_demo

    if _rerun_missing(args.rerun, "demo"):
        return 2
    try:
        config = DemoConfig(
            checkpoint=args.checkpoint,
            duration=args.duration or None,
            http_port=args.http_port,
            zenoh_port=args.zenoh_port,
            robot_id=args.robot_id,
            vx=args.vx,
            realtime_factor=args.realtime_factor,
            seed=args.seed,
            rerun=args.rerun,
        )
    except ValueError as exc:
        print(f"diffuseloco demo: {exc}", file=sys.stderr)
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
    p.add_argument(
        "--robot-id",
        default=_env("ROBOT_ID", "go1"),
        help="robot id, or `auto` for the host name (env DIFFUSELOCO_ROBOT_ID)",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        default=_env("LOCKSTEP", "") not in ("", "0", "false"),
        help="wait for every reply (deterministic) instead of the wall clock (env DIFFUSELOCO_LOCKSTEP)",
    )
    p.add_argument(
        "--realtime-factor",
        type=float,
        default=_env("REALTIME_FACTOR", "1.0"),
        help="simulated seconds per wall second in real-time mode (env DIFFUSELOCO_REALTIME_FACTOR)",
    )
    p.add_argument(
        "--duration", type=float, default=0.0, help="simulated seconds; 0 = until Ctrl-C"
    )
    p.add_argument("--video", default="", help="write an MP4 of the run here (rendered at the end)")
    p.add_argument(
        "--rerun",
        default="",
        help="log the run for the Rerun viewer: FILE.rrd or a rerun+http:// viewer address (extra: rerun)",
    )
    p.add_argument("--seed", type=int, default=_env("SEED", "0"), help="episode e uses seed+e")
    p.add_argument(
        "--history",
        type=int,
        default=_env("HISTORY", "8"),
        help="h tokens per request; must match the checkpoint (env DIFFUSELOCO_HISTORY)",
    )
    p.add_argument(
        "--default-height",
        type=float,
        default=_env("DEFAULT_HEIGHT", str(go1.HOME_TRUNK_HEIGHT)),
        help="base height (m) of the stand-in-place goal used until a goal arrives",
    )
    p.add_argument("--reply-timeout", type=float, default=5.0, help="s, lockstep wait per reply")
    p.add_argument(
        "--startup-wait",
        type=float,
        default=_env("STARTUP_WAIT", "10"),
        help="s to wait for a reachable policy server before tick 0, then start in SAFE",
    )
    p.add_argument("--randomize", action="store_true", help="random dynamics per episode")
    p.add_argument(
        "--trusted-servers",
        default=_env("TRUSTED_SERVERS", ""),
        help="comma-separated server ids whose replies count; empty: any server holding a "
        "liveliness token (env DIFFUSELOCO_TRUSTED_SERVERS)",
    )
    p.add_argument(
        "--episode-ticks", type=int, default=0, help="reset every N ticks (0: on falls only)"
    )
    p.add_argument("--json", default="", help="write the run summary JSON here")
    add_zenoh_arguments(p)
    p.set_defaults(func=_robot)

    r = sub.add_parser(
        "record", help="record robots' published states into a zarr training dataset"
    )
    r.add_argument("--out", required=True, help="zarr store to write, e.g. data/recorded.zarr")
    r.add_argument("--duration", type=float, default=0.0, help="s of wall time; 0 = until Ctrl-C")
    add_zenoh_arguments(r)
    r.set_defaults(func=_record)

    d = sub.add_parser(
        "demo",
        help="one command: Zenoh on loopback, the server, the control surface and one walking robot",
    )
    d.add_argument(
        "--checkpoint", default="", help="ONNX checkpoint (default checkpoints/go1_walk.onnx)"
    )
    d.add_argument(
        "--duration", type=float, default=0.0, help="s, then print a summary; 0 = until Ctrl-C"
    )
    d.add_argument("--http-port", type=int, default=8000)
    d.add_argument("--zenoh-port", type=int, default=7447)
    d.add_argument("--robot-id", default="go1")
    d.add_argument(
        "--vx", type=float, default=0.5, help="first forward-velocity goal, m/s (0: stand)"
    )
    d.add_argument("--realtime-factor", type=float, default=1.0)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument(
        "--rerun",
        default="",
        help="log the run for the Rerun viewer: FILE.rrd or a rerun+http:// viewer address (extra: rerun)",
    )
    d.set_defaults(func=_demo)
