"""`diffuseloco eval`: run a suite of goals, print a markdown table, write JSON, plots and video.

diffuseloco eval --policy expert:trot --suite paper --trials 5 --json out.json
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sim.evaluation.policies import Policy, ServedPolicy

if TYPE_CHECKING:
    from sim.cli import EvalSettings

logger = logging.getLogger(__name__)


def _goals(args: EvalSettings):
    from sim.evaluation.suites import SCHEDULES, SUITES, SuiteGoal

    if args.goal:
        parts = [float(x) for x in args.goal.split(",")]
        if len(parts) != 3:
            raise ValueError(f"`--goal` must be vx,yaw_rate,height. Got {args.goal!r}.")
        return (SuiteGoal("custom", tuple(parts)),)
    if args.suite in SCHEDULES:
        return SCHEDULES[args.suite]
    if args.suite not in SUITES:
        raise ValueError(
            f"`--suite` must be one of {sorted({*SUITES, *SCHEDULES})}. Got {args.suite!r}."
        )
    return SUITES[args.suite]


def evaluate(
    policy_spec: str | Policy,
    goals,
    trials: int,
    seed: int = 0,
    duration: float = 20.0,
    nominal: bool = False,
    friction: float | None = None,
    payload: float | None = None,
    push: bool = False,
    plots: str = "",
    video: str = "",
    model: str = "",
    rerun: str = "",
    heading_gain: float = 0.0,
    stand_after: float = 0.0,
) -> list[dict]:
    """Run `trials` trials per goal; returns one result dict per goal (see the JSON layout).
    `model`: another Go1 MJCF (same joint, actuator, site and geom names) to evaluate on.
    `rerun`: log every trial (entity `{goal name}/trial_{k}`) to this .rrd file or viewer.
    `heading_gain`: the robot's heading hold (sim.heading_hold) at this gain; 0 leaves it off.
    `stand_after`: the robot's stand hold (sim.stand_hold) after this many s of stop goal; 0: off."""
    from sim.evaluation import metrics
    from sim.evaluation.policies import resolve_policy
    from sim.evaluation.rollout import heading_hold_for, rollout, stand_hold_for
    from sim.evaluation.suites import trial_dynamics, trial_seed

    env = make_env(model)
    policy = resolve_policy(policy_spec) if isinstance(policy_spec, str) else policy_spec
    hold = heading_hold_for(policy, heading_gain, env.config.control_dt)
    stand = stand_hold_for(policy, stand_after, env)
    rerun_log = None
    if rerun:
        from sim.rerun_log import RerunLog

        rerun_log = RerunLog(rerun)
    results = []
    for gi, sg in enumerate(goals):
        goal = np.array(sg.goal)
        quantity = metrics.tracked_quantity(goal)
        col = 0 if quantity == "vx" else 1
        per_trial = []
        for k in range(trials):
            dyn = trial_dynamics(seed, gi, k, nominal, friction, payload, push)
            recorder = None
            if video and gi == 0 and k == 0:
                from sim.evaluation.video import VideoRecorder

                recorder = VideoRecorder(env)
            hooks = [recorder] if recorder is not None else []
            if rerun_log is not None:
                from sim.rerun_log import TrialLogger

                hooks.append(TrialLogger(rerun_log, f"{sg.name}/trial_{k}", goal, policy))
            trial = rollout(
                env,
                policy,
                goal,
                dyn,
                seed=trial_seed(seed, gi, k),
                max_time=duration,
                on_step=_all_of(hooks),
                heading_hold=hold,
                stand_hold=stand,
            )
            if recorder is not None:
                logger.info("video written to %s", recorder.save(video))
            measured = trial.vx if col == 0 else trial.yaw_rate
            per_trial.append(
                {
                    "fell": trial.fell,
                    "duration_s": trial.duration,
                    "distance_m": trial.distance,
                    "ev_pct": metrics.finite_or_none(
                        metrics.velocity_error_pct(trial.time, measured, goal[col])
                    ),
                    "rms_err": metrics.finite_or_none(
                        metrics.rms_error(trial.time, measured, goal[col])
                    ),
                    "mean_vx": float(np.mean(trial.vx[trial.time > 3.0]))
                    if trial.duration > 3
                    else None,
                    "mean_yaw_rate": float(np.mean(trial.yaw_rate[trial.time > 3.0]))
                    if trial.duration > 3
                    else None,
                    "peak_torque": float(trial.torque.max()) if len(trial.torque) else 0.0,
                    "gait_share": metrics.gait_share(trial.time, trial.contacts),
                    # As applied: on another description its own joint and contact values.
                    "dynamics": {
                        n: float(v)
                        for n, v in zip(
                            trial.dynamics.field_names(), trial.dynamics.to_array(), strict=True
                        )
                    },
                }
            )
            if plots and k == 0:
                from sim.evaluation.plots import plot_trial

                plot_trial(trial, plots, sg.name)
        evs = [t["ev_pct"] for t in per_trial if not t["fell"] and t["ev_pct"] is not None]
        rms = [t["rms_err"] for t in per_trial if not t["fell"] and t["rms_err"] is not None]
        shares: dict[str, float] = {}
        for t in per_trial:
            for g, v in t["gait_share"].items():
                shares[g] = shares.get(g, 0.0) + v / len(per_trial)
        results.append(
            {
                "name": sg.name,
                "goal": dict(zip(("vx", "yaw_rate", "height"), map(float, sg.goal), strict=True)),
                "tracked": quantity,
                "trials": trials,
                "stability_pct": metrics.stability_pct([t["fell"] for t in per_trial]),
                "ev_pct_mean": float(np.mean(evs)) if evs else None,
                "ev_pct_std": float(np.std(evs)) if evs else None,
                "rms_err_mean": float(np.mean(rms)) if rms else None,
                "gait_share": shares,
                "per_trial": per_trial,
            }
        )
    if rerun_log is not None:
        rerun_log.close()
    return results


def make_env(model: str = ""):
    """The simulated Go1, on `model` (an MJCF path) when given, else the project's own."""
    from sim.env import EnvConfig, Go1Env

    return Go1Env(EnvConfig(model_path=model) if model else EnvConfig())


def markdown_table(policy: str, results: list[dict]) -> str:
    def fmt(x, spec=".1f"):
        return "—" if x is None else format(x, spec)

    lines = [
        f"policy `{policy}`",
        "",
        "| goal | vx | yaw | trials | stability % | E_v % (mean ± std) | RMS err | gait |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        gait = ", ".join(
            f"{g} {v:.0%}" for g, v in sorted(r["gait_share"].items(), key=lambda x: -x[1])
        )
        lines.append(
            f"| {r['name']} | {r['goal']['vx']:.2f} | {r['goal']['yaw_rate']:+.2f} | {r['trials']} | "
            f"{r['stability_pct']:.0f} | {fmt(r['ev_pct_mean'])} ± {fmt(r['ev_pct_std'])} | "
            f"{fmt(r['rms_err_mean'], '.3f')} | {gait} |"
        )
    return "\n".join(lines)


def _all_of(hooks: list):
    """One `on_step` hook that calls each of `hooks` (None when there are none)."""
    if not hooks:
        return None

    def call(env, obs) -> None:
        for hook in hooks:
            hook(env, obs)

    return call


def _served_info(policy: ServedPolicy) -> dict:
    """Which checkpoints answered, and the round trips, of a policy served over Zenoh."""
    if not isinstance(policy, ServedPolicy):
        raise TypeError(f"`--via zenoh` needs a ServedPolicy. Got {type(policy).__name__}.")
    rtt = np.asarray(policy.round_trip_ms or [np.nan])
    return {
        "checkpoint_ids": sorted(policy.checkpoint_ids),
        "round_trip_ms_p50": float(np.nanmedian(rtt)),
        "round_trip_ms_p99": float(np.nanpercentile(rtt, 99)),
        "requests": int(rtt.size),
    }


def run_eval(args: EvalSettings) -> int:
    from sim.evaluation.video import VideoUnavailable

    goals = _goals(args)
    via = getattr(args, "via", "inprocess")
    served = contextlib.nullcontext(args.policy)
    if via == "zenoh":
        from sim.evaluation.policies import served_policy

        served = served_policy(args.policy)
    from sim.evaluation.suites import GoalSchedule

    if any(isinstance(g, GoalSchedule) for g in goals):
        if args.rerun:
            print("error: --rerun logs goal suites; schedule suites are not supported yet")
            return 2
        return _run_schedules(args, goals, served, via)
    if args.rerun:
        from sim.rerun_log import require_rerun

        try:
            require_rerun()
        except RuntimeError as exc:
            print(f"error: {exc}")
            return 2
    try:
        with served as policy:
            results = evaluate(
                policy,
                goals,
                args.trials,
                seed=args.seed,
                duration=args.duration,
                nominal=args.nominal,
                friction=args.friction,
                payload=args.payload,
                push=args.push,
                plots=args.plots,
                video=args.video,
                model=args.model,
                rerun=args.rerun,
                heading_gain=args.heading_gain,
                stand_after=args.stand_after,
            )
            served_info = _served_info(policy) if via == "zenoh" else None
    except VideoUnavailable as exc:
        print(f"error: --video: {exc}")
        return 2
    print(markdown_table(args.policy, results))
    _write_json(args, via, results, served_info)
    return 0


def _checkpoint_id(policy_spec: str) -> str | None:
    """The content id (server.engine.checkpoint_id_of) of a `checkpoint:PATH` policy, so a result
    file still names the weights it measured after the file at PATH is replaced."""
    kind, _, path = policy_spec.partition(":")
    if kind != "checkpoint" or not Path(path).is_file():
        return None
    from server.engine import checkpoint_id_of

    return checkpoint_id_of(Path(path).read_bytes())


def _write_json(
    args: EvalSettings, via: str, results: list[dict], served_info: dict | None = None
) -> None:
    """The `--json` file of an eval run (any suite)."""
    from sim.evaluation.rollout import stand_hold_config

    if not args.json_out:
        return
    Path(args.json_out).parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "policy": args.policy,
        "checkpoint_id": _checkpoint_id(args.policy),
        "via": via,
        "suite": "custom" if args.goal else args.suite,
        "seed": args.seed,
        "model": args.model or None,
        "heading_gain": args.heading_gain,
        "stand_after": args.stand_after,
        # The whole hold as it ran: its release changed on 2026-12-24 (sim.stand_hold).
        "stand_hold": (
            dataclasses.asdict(stand_hold_config(args.stand_after)) if args.stand_after else None
        ),
        # The conditions that change the trials' dynamics draw (sim.evaluation.suites.trial_dynamics).
        "dynamics": {
            "nominal": args.nominal,
            "friction": args.friction,
            "payload": args.payload,
            "push": args.push,
        },
        "results": results,
    }
    if served_info:
        payload["served"] = served_info
    Path(args.json_out).write_text(json.dumps(payload, indent=2))


def _run_schedules(args: EvalSettings, schedules, served, via: str) -> int:
    from sim.evaluation.transitions import evaluate_schedules, markdown_table

    with served as policy:
        results = evaluate_schedules(
            policy,
            schedules,
            args.trials,
            seed=args.seed,
            plots=args.plots,
            env=make_env(args.model),
            heading_gain=args.heading_gain,
            stand_after=args.stand_after,
        )
    print(markdown_table(args.policy, results, args.suite))
    _write_json(args, via, results)
    return 0
