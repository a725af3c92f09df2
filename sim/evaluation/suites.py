"""Named goal suites and per-trial dynamics for evaluation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol import go1
from sim.randomization import Dynamics, DynamicsRanges, sample_dynamics

DEFAULT_HEIGHT = go1.HOME_TRUNK_HEIGHT  # m, the stand height


@dataclass(frozen=True)
class SuiteGoal:
    name: str
    goal: tuple[float, float, float]  # vx m/s, yaw_rate rad/s, height m


SUITES: dict[str, tuple[SuiteGoal, ...]] = {
    # Paper "Evaluation": forward walking and turning at 0.3 m/s.
    "paper": (
        SuiteGoal("forward_0.3", (0.3, 0.0, DEFAULT_HEIGHT)),
        SuiteGoal("forward_0.5", (0.5, 0.0, DEFAULT_HEIGHT)),
        SuiteGoal("forward_0.7", (0.7, 0.0, DEFAULT_HEIGHT)),
        SuiteGoal("turn_left_0.3", (0.3, 0.3, DEFAULT_HEIGHT)),
        SuiteGoal("turn_right_0.3", (0.3, -0.3, DEFAULT_HEIGHT)),
    ),
    "smoke": (SuiteGoal("forward_0.5", (0.5, 0.0, DEFAULT_HEIGHT)),),
}


@dataclass(frozen=True)
class GoalSchedule:
    """Goals that change during a trial: consecutive (duration s, goal) segments."""

    name: str
    segments: tuple[tuple[float, tuple[float, float, float]], ...]

    def __post_init__(self) -> None:
        if not self.segments or any(d <= 0 for d, _ in self.segments):
            raise ValueError(f"`segments` must be (duration > 0, goal) pairs. Got {self.segments}.")

    @property
    def duration(self) -> float:
        return float(sum(d for d, _ in self.segments))

    def boundaries(self) -> list[tuple[float, float]]:
        """(start, end) time of each segment, s."""
        out, t = [], 0.0
        for d, _ in self.segments:
            out.append((t, t + d))
            t += d
        return out

    def goal_at(self, time: float) -> np.ndarray:
        for (start, end), (_, goal) in zip(self.boundaries(), self.segments, strict=True):
            if start <= time < end:
                return np.asarray(goal, dtype=np.float64)
        return np.asarray(self.segments[-1][1], dtype=np.float64)


STOP_GOAL = (0.0, 0.0, DEFAULT_HEIGHT)


def _stop_and_go(
    cycles: int = 3, stop_s: float = 2.0, name: str = "stop_and_go_0.5"
) -> GoalSchedule:
    walk, stop = (5.0, (0.5, 0.0, DEFAULT_HEIGHT)), (stop_s, STOP_GOAL)
    return GoalSchedule(name, (walk, stop) * cycles + (walk,))


def _segments(
    name: str, seconds: float, goals: tuple[tuple[float, float, float], ...]
) -> GoalSchedule:
    return GoalSchedule(name, tuple((seconds, goal) for goal in goals))


_FWD_03, _FWD_05, _FWD_07 = ((vx, 0.0, DEFAULT_HEIGHT) for vx in (0.3, 0.5, 0.7))
_LEFT, _RIGHT = ((0.3, yaw, DEFAULT_HEIGHT) for yaw in (0.3, -0.3))  # the paper's turns


# Paper Fig. 5 and its appendix: gait transitions under changing goals.
SCHEDULES: dict[str, tuple[GoalSchedule, ...]] = {
    "transitions": (
        _stop_and_go(),
        GoalSchedule(
            "forward_turn_forward",
            (
                (5.0, (0.4, 0.0, DEFAULT_HEIGHT)),
                (5.0, (0.3, 0.3, DEFAULT_HEIGHT)),
                (5.0, (0.4, 0.0, DEFAULT_HEIGHT)),
            ),
        ),
        GoalSchedule(
            "slow_fast_slow",
            (
                (5.0, (0.3, 0.0, DEFAULT_HEIGHT)),
                (5.0, (0.7, 0.0, DEFAULT_HEIGHT)),
                (5.0, (0.3, 0.0, DEFAULT_HEIGHT)),
            ),
        ),
    ),
    # Standing still: from the start, and stops longer than the data's (collect's `stop_time`,
    # 1-3 s by default) before walking on. A robot is told to stand for as long as its user likes.
    "stands": (
        GoalSchedule("stand_20", ((20.0, STOP_GOAL),)),
        _stop_and_go(cycles=2, stop_s=4.0, name="stop_4_and_go_0.5"),
        _stop_and_go(cycles=2, stop_s=8.0, name="stop_8_and_go_0.5"),
    ),
    # Goals that change every few seconds, as a user at the control page sets them: turn after
    # turn with straights between (the heading hold's owed heading carries into each straight)
    # and a joystick-like walk through every paper goal and a stop.
    "goal_changes": (
        _segments(
            "turns_between_straights", 4.0, (_LEFT, _FWD_05, _RIGHT, _FWD_05, _LEFT, _FWD_03)
        ),
        _segments(
            "joystick_3s",
            3.0,
            (_FWD_03, _FWD_07, _LEFT, _FWD_05, _RIGHT, STOP_GOAL, _FWD_05, _LEFT, _RIGHT, _FWD_07),
        ),
    ),
}

# Evaluation draws gains, payload and friction like the dataset, but no kicks unless asked.
EVAL_RANGES = DynamicsRanges(kick_probability=0.0)
PUSH_INTERVAL = 3.0  # s
PUSH_SPEED = 0.3  # m/s


def trial_dynamics(
    seed: int,
    goal_index: int,
    trial: int,
    nominal: bool = False,
    friction: float | None = None,
    payload: float | None = None,
    push: bool = False,
) -> Dynamics:
    """Each trial's own dynamics, reproducible from (seed, goal index, trial)."""
    if nominal:
        dyn = Dynamics.nominal()
    else:
        rng = np.random.default_rng(np.random.SeedSequence((seed, goal_index, trial)))
        dyn = sample_dynamics(rng, EVAL_RANGES)
    changes: dict[str, float] = {}
    if friction is not None:
        changes["friction"] = friction
    if payload is not None:
        changes["payload"] = payload
    if push:
        changes.update(kick_interval=PUSH_INTERVAL, kick_speed=PUSH_SPEED)
    return dyn.replace(**changes) if changes else dyn


def trial_seed(seed: int, goal_index: int, trial: int) -> int:
    """The env seed (kick timing, sensor noise) of trial `trial` of goal `goal_index` in a run at
    `seed`; with `trial_dynamics` it names the trial, so a replay or probe reruns what eval ran.
    Distinct for up to 5 goals (and 5 schedules, see `schedule_trial_seed`) of up to 100 trials,
    (`diffuseloco eval` refuses more trials; a test holds every suite to the goal count)."""
    return seed * 1000 + goal_index * 100 + trial


# A goal schedule draws its trials apart from the goals of the same index.
SCHEDULE_DYNAMICS_OFFSET = 100
SCHEDULE_SEED_OFFSET = 500


def schedule_trial_dynamics(seed: int, schedule_index: int, trial: int) -> Dynamics:
    """Each goal-schedule trial's own dynamics, reproducible from (seed, schedule index, trial)."""
    return trial_dynamics(seed, SCHEDULE_DYNAMICS_OFFSET + schedule_index, trial)


def schedule_trial_seed(seed: int, schedule_index: int, trial: int) -> int:
    """The env seed of a goal-schedule trial (see `trial_seed`)."""
    return trial_seed(seed, 0, trial) + SCHEDULE_SEED_OFFSET + schedule_index * 100
