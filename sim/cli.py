"""`diffuseloco collect` and `diffuseloco eval`: the simulator's subcommands.

    diffuseloco collect --out data/go1_1m.zarr --transitions 1000000 --workers 2 --seed 0
    diffuseloco collect --out data/go1_walk_handover.zarr --experts trot,pace \
        --handover-policy checkpoint:checkpoints/go1_walk.onnx --handover-probability 0.5
    diffuseloco eval --policy expert:trot --suite paper --trials 5 --json out.json

Every flag also reads an environment variable `DIFFUSELOCO_<FLAG>` and a key of a `--config-file`
(protocol.settings). Heavy imports (mujoco, zarr, matplotlib) happen inside the command functions.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Literal

from pydantic import Field, model_validator

from protocol.settings import POSITIONAL, Settings, SettingsError, add_arguments, from_args


class CollectSettings(Settings):
    """What `diffuseloco collect` can be told."""

    out: str = Field(description="output zarr store, e.g. data/go1_1m.zarr")
    transitions: int = Field(1_000_000, description="transitions to collect")
    workers: int = Field(2, description="worker processes")
    seed: int = Field(0, description="base seed of the episodes")
    experts: str = Field("", description="comma list, default: all registered gaits")
    shard_size: int = Field(0, ge=0, description="transitions per resumable shard (0: 25000)")
    episode_time: str = Field("", description="lo,hi s: episode length range (default 10,20)")
    stop_probability: float | None = Field(
        None, description="share of goal segments that are stops (default 0.2); 0: never stop"
    )
    stop_time: str = Field("", description="lo,hi s: length of a stop (default 1,3)")
    first_stop_probability: float | None = Field(
        None,
        description="share of episodes that begin standing for a stop's length, then walk off "
        "in a gait drawn anew (default 0)",
    )
    action_noise: float | None = Field(
        None,
        description="share of episodes whose applied joint targets get time-correlated noise "
        "(std 0.02-0.08 rad, not recorded in the actions) so the data shows recoveries (default 0)",
    )
    handover_policy: str = Field(
        "",
        description="checkpoint:PATH: a learned policy drives the first ticks of a share of the "
        "episodes, then the expert takes over (history only, never a training target)",
    )
    handover_probability: float = Field(0.5, description="share of episodes handed over")
    handover_ticks: str = Field("5,50", description="lo,hi: 50 Hz ticks the policy drives")
    handover_takeover: str = Field(
        "at_speed_in_stride",
        description="how the expert takes over: at_speed_in_stride (at the robot's speed, its "
        "clock in the feet's stride), at_speed (clock restarted) or reset (a start from the "
        "stand); the older two make earlier datasets again",
    )
    no_progress: bool = Field(False, description="no progress bar")

    @model_validator(mode="after")
    def _valid_collection(self) -> CollectSettings:
        self.collect_config()  # a bad value fails here, naming its field
        return self

    def collect_config(self) -> Any:
        """The sim.collect.CollectConfig these settings describe (unset ones keep its defaults)."""
        from sim.collect import CollectConfig

        kwargs: dict[str, Any] = {}
        if self.experts:
            kwargs["experts"] = tuple(e.strip() for e in self.experts.split(",") if e.strip())
        if self.shard_size:
            kwargs["shard_size"] = self.shard_size
        for name in ("episode_time", "stop_time"):
            if text := getattr(self, name):
                bounds = [float(x) for x in text.split(",")]
                if len(bounds) != 2:
                    raise ValueError(f"`{name}` must be lo,hi. Got {text!r}.")
                kwargs[name] = (bounds[0], bounds[1])
        for name in ("stop_probability", "first_stop_probability"):
            if (value := getattr(self, name)) is not None:
                kwargs[name] = value
        if self.action_noise is not None:
            from sim.randomization import DynamicsRanges

            kwargs["ranges"] = DynamicsRanges(action_noise_probability=self.action_noise)
        if self.handover_policy:
            kwargs["handover"] = self._handover()
        return CollectConfig(
            out=self.out,
            transitions=self.transitions,
            workers=self.workers,
            seed=self.seed,
            **kwargs,
        )

    def _handover(self) -> Any:
        """The HandoverConfig, naming the weights `handover_policy` resolves to now."""
        from sim.collect import HandoverConfig
        from sim.evaluation.policies import SequencePolicy, is_expert, policy_factory

        bounds = [int(x) for x in self.handover_ticks.split(",")]
        if len(bounds) != 2:
            raise ValueError(f"`handover_ticks` must be lo,hi. Got {self.handover_ticks!r}.")
        try:
            policy = policy_factory(self.handover_policy)()
        except Exception as exc:  # a bad spec, or the resolver's own error (unreadable checkpoint)
            raise ValueError(f"`handover_policy` {self.handover_policy!r}: {exc}") from exc
        checkpoint_id = getattr(policy, "checkpoint_id", "")
        if is_expert(policy) or not isinstance(policy, SequencePolicy) or not checkpoint_id:
            raise ValueError(
                f"`handover_policy` must be a learned policy with a checkpoint id, e.g. "
                f"checkpoint:PATH. Got {self.handover_policy!r}."
            )
        return HandoverConfig(
            policy=self.handover_policy,
            checkpoint_id=checkpoint_id,
            probability=self.handover_probability,
            ticks=(bounds[0], bounds[1]),
            takeover=self.handover_takeover,
        )


class EvalSettings(Settings):
    """What `diffuseloco eval` can be told (sim.evaluation.cli.run_eval reads them)."""

    policy: str = Field(description="expert:NAME or another registered prefix (checkpoint:PATH)")
    suite: str = Field(
        "paper",
        description="paper, smoke, or the goal schedules transitions, stands or goal_changes",
    )
    # At most 100: trial_seed gives each goal 100 env seeds; more would rerun another trial's.
    trials: int = Field(5, ge=1, le=100, description="trials per goal (at most 100)")
    json_out: str = Field(
        "", description="write the results JSON here", json_schema_extra={"flag": "--json"}
    )
    goal: str = Field("", description="vx,yaw_rate,height: one custom goal instead of a suite")
    friction: float | None = Field(None, description="ground friction (instead of randomized)")
    payload: float | None = Field(None, description="kg added to the trunk")
    push: bool = Field(False, description="random base-velocity kicks")
    nominal: bool = Field(False, description="nominal dynamics (no randomization)")
    video: str = Field("", description="write an mp4 of the first trial")
    rerun: str = Field(
        "",
        description="log every trial for the Rerun viewer: FILE.rrd or a rerun+http:// address "
        "(extra: rerun)",
    )
    plots: str = Field("", description="directory for contact-map and velocity plots")
    seed: int = Field(
        0,
        ge=0,
        description="trial k of goal g runs env seed 1000*seed + 100*g + k (a schedule's: "
        "1000*seed + 500 + 100*g + k), which also keys its dynamics and sampling noise",
    )
    via: Literal["inprocess", "zenoh"] = Field(
        "inprocess",
        description="zenoh: run checkpoint:PATH through a real server process and the Zenoh client",
    )
    duration: float = Field(20.0, gt=0.0, description="s, longest trial")
    model: str = Field(
        "",
        description="evaluate on another Go1 MJCF (same joint, actuator, site and geom names), "
        "with its own joint damping, armature, friction loss and contact softness (not randomized)",
    )
    heading_gain: float = Field(
        0.0,
        ge=0.0,
        le=5.0,
        description="rad/s per rad: the robot's heading hold between the goal and a checkpoint "
        "(sim.heading_hold); 0 leaves it off",
    )
    stand_after: float = Field(
        0.0,
        ge=0.0,
        le=60.0,
        description="s of unbroken stop goal after which the robot holds its stand pose itself "
        "(sim.stand_hold) until a moving goal arrives; 0 leaves standing to the checkpoint",
    )


class ModesSettings(Settings):
    """What `diffuseloco diagnose modes` can be told."""

    checkpoint: str = Field(
        description="an .onnx path, or PREFIX:VALUE as for eval --policy",
        json_schema_extra=POSITIONAL,
    )
    experts: str = Field("trot,pace", description="comma list of reference experts")
    resets: int = Field(6, ge=1, description="held-out resets per goal")
    draws: int = Field(30, ge=1, description="sampled plans per window")
    seed: int = Field(0, description="seed of the resets and draws")
    json_out: str = Field(
        "", description="write the full report here", json_schema_extra={"flag": "--json"}
    )
    plot: str = Field("", description="write the histogram PNG here")


class DatasetExportSettings(Settings):
    """What `diffuseloco dataset export` can be told."""

    data: str = Field(
        description="the collected zarr store, e.g. data/go1_1m.zarr", json_schema_extra=POSITIONAL
    )
    format: Literal["lerobot"] = Field(description="lerobot: LeRobot v3.0")
    out: str = Field(description="output folder (replaced if it exists)")


def _collect(args: argparse.Namespace) -> int:
    from sim.collect import ShardsMismatch, collect

    settings: CollectSettings = from_args(args)
    cfg = settings.collect_config()
    factory = None
    if cfg.handover is not None:
        from sim.evaluation.policies import policy_factory

        factory = policy_factory(cfg.handover.policy)
    try:
        summary = collect(cfg, show_progress=not settings.no_progress, policy_factory=factory)
    except ShardsMismatch as exc:  # raised before any worker starts: one line, exit 2
        raise SettingsError(str(exc)) from exc
    print(json.dumps(summary, indent=2))
    return 0


def _eval(args: argparse.Namespace) -> int:
    settings: EvalSettings = from_args(args)
    if settings.video:
        # MuJoCo picks its GL backend when first imported, and sim.evaluation.cli imports it.
        from sim.evaluation.video import prepare_gl

        prepare_gl()
    from sim.evaluation.cli import run_eval

    return run_eval(settings)


def _diagnose_modes(args: argparse.Namespace) -> int:
    from sim.evaluation.modes import ModeCensusConfig, format_report, plot_report, run_census
    from sim.evaluation.policies import resolve_policy

    settings: ModesSettings = from_args(args)
    checkpoint = settings.checkpoint
    spec = checkpoint if ":" in checkpoint else f"checkpoint:{checkpoint}"
    cfg = ModeCensusConfig(
        experts=tuple(e.strip() for e in settings.experts.split(",") if e.strip()),
        resets=settings.resets,
        draws=settings.draws,
        seed=settings.seed,
    )
    report = run_census(resolve_policy(spec), cfg)
    report["policy"] = spec
    print(format_report(report))
    if settings.json_out:
        from pathlib import Path

        Path(settings.json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(settings.json_out).write_text(json.dumps(report))
    if settings.plot:
        plot_report(report, settings.plot)
    return 0


def _dataset_export(args: argparse.Namespace) -> int:
    from sim.lerobot_export import export_lerobot

    settings: DatasetExportSettings = from_args(args)
    try:
        info = export_lerobot(settings.data, settings.out)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"diffuseloco dataset export: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {info['total_episodes']} episodes, {info['total_frames']} frames at "
        f"{info['fps']} fps (LeRobot {info['codebase_version']}) to {settings.out}"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `collect`, `eval`, `diagnose` and `dataset` to the `diffuseloco` command line."""
    p = sub.add_parser("collect", help="collect the expert dataset (zarr) on randomized dynamics")
    add_arguments(p, CollectSettings)
    p.set_defaults(func=_collect)

    ds = sub.add_parser("dataset", help="work with a collected dataset")
    ds_sub = ds.add_subparsers(dest="dataset_command", metavar="COMMAND", required=True)
    x = ds_sub.add_parser("export", help="write a collected dataset in another project's layout")
    add_arguments(x, DatasetExportSettings)
    x.set_defaults(func=_dataset_export)

    e = sub.add_parser("eval", help="evaluate a policy or expert on a suite of goals in simulation")
    add_arguments(e, EvalSettings)
    e.set_defaults(func=_eval)

    d = sub.add_parser("diagnose", help="diagnostics of a trained policy")
    dsub = d.add_subparsers(dest="diagnostic", metavar="DIAGNOSTIC", required=True)
    m = dsub.add_parser(
        "modes", help="census of sampled plans against each expert's own next actions"
    )
    add_arguments(m, ModesSettings)
    m.set_defaults(func=_diagnose_modes)
