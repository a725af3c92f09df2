"""Run one closed-loop trial and record it.

Experts act on the true state at tick t with no delay. A `SequencePolicy` runs with the paper's timing
(docs/architecture.md §4) through `sim.receding_horizon.RecedingHorizon`: a_t is the first action of the
plan requested at tick t−1 from the history ending at (s_{t−1}, a_{t−2}), and only a plan's first action
is ever applied.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.env import Go1Env, Observation
from sim.evaluation.policies import Policy, is_expert
from sim.evaluation.suites import GoalSchedule
from sim.heading_hold import HeadingHold, HeadingHoldConfig
from sim.randomization import Dynamics
from sim.receding_horizon import RecedingHorizon
from sim.stand_hold import StandHold, StandHoldConfig, StandPose


@dataclass
class Trial:
    """Per-step records of one trial (T steps), all numpy arrays."""

    time: np.ndarray  # (T,) s
    goal: np.ndarray  # (T, 3)
    vx: np.ndarray  # (T,) true body-frame forward velocity, m/s
    yaw_rate: np.ndarray  # (T,) true body yaw rate, rad/s
    contacts: np.ndarray  # (T, 4) bool
    fallen: np.ndarray  # (T,) bool
    torque: np.ndarray  # (T, 12) peak |τ| over the tick's substeps, N·m
    distance: float  # m of horizontal travel
    dynamics: Dynamics

    @property
    def fell(self) -> bool:
        return bool(self.fallen.any())

    @property
    def duration(self) -> float:
        return float(self.time[-1]) if len(self.time) else 0.0


def heading_hold_for(policy: Policy, gain: float, control_dt: float) -> HeadingHold | None:
    """The robot's heading hold at `gain` for `policy` (None when `gain` is 0 or the policy is an
    expert), bounded by the checkpoint's yaw-rate range where the policy names its goal ranges."""
    if gain == 0.0 or is_expert(policy):
        return None
    ranges = getattr(policy, "goal_ranges", None) or {}
    yaw_range = ranges.get("yaw_rate")
    return HeadingHold(
        HeadingHoldConfig(gain=gain),
        control_dt,
        yaw_rate_range=None if yaw_range is None else (float(yaw_range[0]), float(yaw_range[1])),
    )


def stand_hold_config(after: float, **overrides) -> StandHoldConfig:
    """The hold an evaluation runs after `after` s of stop goal: the robot's, with `overrides`
    (a probe's other StandHoldConfig fields)."""
    return StandHoldConfig(after=after, **overrides)


def stand_hold_for(policy: Policy, after: float, env: Go1Env, **overrides) -> StandHold | None:
    """The robot's stand hold after `after` s of stop goal for `policy` (None when `after` is 0
    or the policy is an expert: experts stand on their own), as `robot_client` builds it."""
    if after == 0.0 or is_expert(policy):
        return None
    config = stand_hold_config(after, **overrides)
    return StandHold(config, StandPose.go1(env.config.kp), env.config.control_dt)


def rollout(
    env: Go1Env,
    policy: Policy,
    goal: np.ndarray | GoalSchedule,
    dynamics: Dynamics,
    seed: int,
    max_time: float = 20.0,
    max_distance: float = 4.0,
    on_step: Callable[[Go1Env, Observation], None] | None = None,
    heading_hold: HeadingHold | None = None,
    stand_hold: StandHold | None = None,
) -> Trial:
    """One trial: until `max_distance` m of travel, `max_time` s, or a fall. A `GoalSchedule`
    runs its whole duration (no distance limit) with the goal of each tick's time.
    `heading_hold`: the robot's outer yaw loop between the goal and a sequence policy (the trial
    records and scores the goal as set); experts steer on their own heading.
    `stand_hold`: the robot holds its stand itself under a lasting stop goal (sim.stand_hold); the
    policy is still asked every tick, so its history and plans run on as on the robot."""
    schedule = goal if isinstance(goal, GoalSchedule) else None
    if schedule is not None:
        max_time, max_distance = schedule.duration, float("inf")
        goal = schedule.goal_at(0.0)
    goal = np.asarray(goal, dtype=np.float64)
    obs = env.reset(seed=seed, dynamics=dynamics)
    expert = is_expert(policy)
    if expert:
        policy.reset(env.truth())
    else:
        policy.reset(seed)
        if heading_hold is not None:
            heading_hold.reset()
        if stand_hold is not None:
            stand_hold.reset()
        driver = RecedingHorizon(policy)
    prev_action: np.ndarray | None = None
    rec: dict[str, list] = {
        k: [] for k in ("time", "goal", "vx", "yaw", "contacts", "fallen", "torque")
    }
    distance = 0.0
    last_xy = env.truth().base_pos[:2]
    n_ticks = round(max_time / env.config.control_dt)
    for _ in range(n_ticks):
        if schedule is not None:
            goal = schedule.goal_at(obs.time)
        if expert:
            action = policy.act(env.truth(), goal)
        else:
            asked = goal if heading_hold is None else heading_hold.policy_goal(obs.state, goal)
            action = driver.act(obs.state, prev_action, asked)
            if stand_hold is not None:
                action, _ = stand_hold.act(goal, obs.state, action)
        obs = env.step(action)
        prev_action = action
        xy = env.data.qpos[:2].copy()
        distance += float(np.linalg.norm(xy - last_xy))
        last_xy = xy
        rec["time"].append(obs.time)
        rec["goal"].append(goal)
        rec["vx"].append(obs.base_lin_vel_body[0])
        rec["yaw"].append(obs.base_ang_vel_body[2])
        rec["contacts"].append(obs.foot_contacts)
        rec["fallen"].append(obs.fallen)
        rec["torque"].append(env.peak_torque.copy())
        if on_step is not None:
            on_step(env, obs)
        if obs.fallen or distance >= max_distance:
            break
    return Trial(
        time=np.array(rec["time"]),
        goal=np.array(rec["goal"]),
        vx=np.array(rec["vx"]),
        yaw_rate=np.array(rec["yaw"]),
        contacts=np.array(rec["contacts"], dtype=bool),
        fallen=np.array(rec["fallen"], dtype=bool),
        torque=np.array(rec["torque"]),
        distance=distance,
        dynamics=env.dynamics,  # as applied (another description keeps its own joint values)
    )
