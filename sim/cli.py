"""`diffuseloco collect` and `diffuseloco eval`: the simulator's subcommands.

    diffuseloco collect --out data/go1_1m.zarr --transitions 1000000 --workers 2 --seed 0
    diffuseloco eval --policy expert:trot --suite paper --trials 5 --json out.json

Heavy imports (mujoco, zarr, matplotlib) happen inside the command functions.
"""

from __future__ import annotations

import argparse
import json
import sys


def _collect(args: argparse.Namespace) -> int:
    from sim.collect import CollectConfig, collect

    kwargs = {}
    if args.experts:
        kwargs["experts"] = tuple(e.strip() for e in args.experts.split(",") if e.strip())
    if args.shard_size:
        kwargs["shard_size"] = args.shard_size
    if args.episode_time:
        lo, hi = (float(x) for x in args.episode_time.split(","))
        kwargs["episode_time"] = (lo, hi)
    if args.stop_probability is not None:
        kwargs["stop_probability"] = args.stop_probability
    if args.action_noise is not None:
        from sim.randomization import DynamicsRanges

        kwargs["ranges"] = DynamicsRanges(action_noise_probability=args.action_noise)
    cfg = CollectConfig(
        out=args.out, transitions=args.transitions, workers=args.workers, seed=args.seed, **kwargs
    )
    summary = collect(cfg, show_progress=not args.no_progress)
    print(json.dumps(summary, indent=2))
    return 0


def _eval(args: argparse.Namespace) -> int:
    if args.video:
        # MuJoCo picks its GL backend when first imported, and sim.evaluation.cli imports it.
        from sim.evaluation.video import prepare_gl

        prepare_gl()
    from sim.evaluation.cli import run_eval

    return run_eval(args)


def _diagnose_modes(args: argparse.Namespace) -> int:
    from sim.evaluation.modes import ModeCensusConfig, format_report, plot_report, run_census
    from sim.evaluation.policies import resolve_policy

    spec = args.checkpoint if ":" in args.checkpoint else f"checkpoint:{args.checkpoint}"
    cfg = ModeCensusConfig(
        experts=tuple(e.strip() for e in args.experts.split(",") if e.strip()),
        resets=args.resets,
        draws=args.draws,
        seed=args.seed,
    )
    report = run_census(resolve_policy(spec), cfg)
    report["policy"] = spec
    print(format_report(report))
    if args.json:
        from pathlib import Path

        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report))
    if args.plot:
        plot_report(report, args.plot)
    return 0


def _dataset_export(args: argparse.Namespace) -> int:
    from sim.lerobot_export import export_lerobot

    try:
        info = export_lerobot(args.data, args.out)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"diffuseloco dataset export: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {info['total_episodes']} episodes, {info['total_frames']} frames at "
        f"{info['fps']} fps (LeRobot {info['codebase_version']}) to {args.out}"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `collect`, `eval`, `diagnose` and `dataset` to the `diffuseloco` command line."""
    p = sub.add_parser("collect", help="collect the expert dataset (zarr) on randomized dynamics")
    p.add_argument("--out", required=True, help="output zarr store, e.g. data/go1_1m.zarr")
    p.add_argument("--transitions", type=int, default=1_000_000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--experts", default="", help="comma list, default: all registered gaits")
    p.add_argument("--shard-size", type=int, default=0, help="transitions per resumable shard")
    p.add_argument(
        "--episode-time", default="", help="lo,hi s: episode length range (default 10,20)"
    )
    p.add_argument(
        "--stop-probability",
        type=float,
        default=None,
        help="share of goal segments that are stops (default 0.2); 0: never stop",
    )
    p.add_argument(
        "--action-noise",
        type=float,
        default=None,
        help="share of episodes whose applied joint targets get time-correlated noise (std "
        "0.02-0.08 rad, not recorded in the actions) so the data shows recoveries (default 0)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_collect)

    ds = sub.add_parser("dataset", help="work with a collected dataset")
    ds_sub = ds.add_subparsers(dest="dataset_command", metavar="COMMAND", required=True)
    x = ds_sub.add_parser("export", help="write a collected dataset in another project's layout")
    x.add_argument("data", help="the collected zarr store, e.g. data/go1_1m.zarr")
    x.add_argument("--format", choices=("lerobot",), required=True, help="lerobot: LeRobot v3.0")
    x.add_argument("--out", required=True, help="output folder (replaced if it exists)")
    x.set_defaults(func=_dataset_export)

    e = sub.add_parser("eval", help="evaluate a policy or expert on a suite of goals in simulation")
    e.add_argument("--policy", required=True, help="expert:NAME or another registered prefix")
    e.add_argument("--suite", default="paper", help="paper, smoke or transitions (goal schedules)")
    e.add_argument("--trials", type=int, default=5)
    e.add_argument("--json", default="", help="write the results JSON here")
    e.add_argument(
        "--goal", default="", help="vx,yaw_rate,height: one custom goal instead of a suite"
    )
    e.add_argument("--friction", type=float, default=None)
    e.add_argument("--payload", type=float, default=None, help="kg added to the trunk")
    e.add_argument("--push", action="store_true", help="random base-velocity kicks")
    e.add_argument("--nominal", action="store_true", help="nominal dynamics (no randomization)")
    e.add_argument("--video", default="", help="write an mp4 of the first trial")
    e.add_argument(
        "--rerun",
        default="",
        help="log every trial for the Rerun viewer: FILE.rrd or a rerun+http:// address (extra: rerun)",
    )
    e.add_argument("--plots", default="", help="directory for contact-map and velocity plots")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument(
        "--via",
        choices=("inprocess", "zenoh"),
        default="inprocess",
        help="zenoh: run checkpoint:PATH through a real server process and the Zenoh client",
    )
    e.add_argument("--duration", type=float, default=20.0, help="s, longest trial")
    e.add_argument(
        "--model",
        default="",
        help="evaluate on another Go1 MJCF (same joint, actuator, site and geom names), with its "
        "own joint damping, armature, friction loss and contact softness (not randomized)",
    )
    e.set_defaults(func=_eval)

    d = sub.add_parser("diagnose", help="diagnostics of a trained policy")
    dsub = d.add_subparsers(dest="diagnostic", metavar="DIAGNOSTIC", required=True)
    m = dsub.add_parser(
        "modes", help="census of sampled plans against each expert's own next actions"
    )
    m.add_argument("checkpoint", help="an .onnx path, or PREFIX:VALUE as for eval --policy")
    m.add_argument("--experts", default="trot,pace", help="comma list of reference experts")
    m.add_argument("--resets", type=int, default=6, help="held-out resets per goal")
    m.add_argument("--draws", type=int, default=30, help="sampled plans per window")
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--json", default="", help="write the full report here")
    m.add_argument("--plot", default="", help="write the histogram PNG here")
    m.set_defaults(func=_diagnose_modes)
