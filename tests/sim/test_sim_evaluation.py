"""Rollout timing with a sequence policy, policy resolution, and a short expert evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from sim.env import STAND_ACTION, Go1Env
from sim.evaluation.cli import evaluate, markdown_table
from sim.evaluation.policies import register_policy_resolver, resolve_policy
from sim.evaluation.rollout import heading_hold_for, rollout, stand_hold_for
from sim.evaluation.suites import (
    SUITES,
    schedule_trial_dynamics,
    schedule_trial_seed,
    trial_dynamics,
    trial_seed,
)
from sim.randomization import Dynamics


class RecordingPolicy:
    """Stands still; plan k is STAND_ACTION + 1e-3·k so the applied plan index is visible."""

    history = 4
    horizon = 3

    def __init__(self) -> None:
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []
        self.goals: list[np.ndarray] = []

    def reset(self, seed: int | None = None) -> None:
        self.calls.clear()
        self.goals.clear()

    def __call__(self, states, prev_actions, goals):
        assert states.shape == (4, 30) and prev_actions.shape == (4, 12) and goals.shape == (4, 3)
        self.calls.append((states.copy(), prev_actions.copy()))
        self.goals.append(goals[-1].copy())
        k = len(self.calls) - 1
        return np.tile(STAND_ACTION + 1e-3 * k, (self.horizon, 1))


def test_sequence_policy_timing() -> None:
    env = Go1Env()
    policy = RecordingPolicy()
    trial = rollout(env, policy, np.array([0.0, 0.0, 0.27]), Dynamics(), seed=0, max_time=0.2)
    assert len(trial.time) == 10 and not trial.fell
    # Tick 0: bootstrap + one request from the same padded history; then one request per tick.
    assert len(policy.calls) == 11
    np.testing.assert_array_equal(policy.calls[0][0], policy.calls[1][0])
    np.testing.assert_allclose(policy.calls[0][1], np.tile(STAND_ACTION, (4, 1)), rtol=1e-6)
    # At tick t the newest token's previous action is a_{t-1} = first action of plan t-1.
    for t in range(1, 10):
        newest_prev_action = policy.calls[t + 1][1][-1]
        np.testing.assert_allclose(newest_prev_action, STAND_ACTION + 1e-3 * (t - 1), atol=1e-6)


def test_heading_hold_changes_the_goal_asked_and_not_the_goal_scored() -> None:
    env = Go1Env()
    policy = RecordingPolicy()  # stands: the heading owed to a left turn grows every tick
    goal = np.array([0.2, 0.3, 0.27])
    hold = heading_hold_for(policy, 1.0, env.config.control_dt)
    trial = rollout(env, policy, goal, Dynamics(), seed=0, max_time=4.0, heading_hold=hold)
    np.testing.assert_array_equal(trial.goal, np.tile(goal, (len(trial.time), 1)))
    asked = np.array([g[1] for g in policy.goals])
    assert np.all(np.diff(asked) >= 0) and asked[0] == pytest.approx(0.3)  # settling
    assert asked[-1] == pytest.approx(0.3 + 0.15)  # 2 s x 0.3 rad/s owed, past the bound
    np.testing.assert_allclose(
        np.array(policy.goals)[:, [0, 2]], np.tile(goal[[0, 2]], (201, 1)), rtol=1e-6
    )
    # A second trial starts with nothing owed.
    rollout(env, policy, goal, Dynamics(), seed=0, max_time=0.1, heading_hold=hold)
    assert policy.goals[-1][1] == pytest.approx(0.3)
    # Off at gain 0 and for experts (they steer on their own heading); bounded by goal ranges.
    assert heading_hold_for(policy, 0.0, 0.02) is None
    assert heading_hold_for(resolve_policy("expert:trot"), 1.0, 0.02) is None
    policy.goal_ranges = {"vx": (0.0, 0.8), "yaw_rate": (-0.32, 0.32), "height": (0.25, 0.3)}
    assert heading_hold_for(policy, 1.0, 0.02).yaw_rate_range == (-0.32, 0.32)


def test_policy_resolution() -> None:
    assert resolve_policy("expert:trot").name == "trot"
    with pytest.raises(ValueError, match="policy"):
        resolve_policy("expert:moonwalk")
    with pytest.raises(ValueError, match="PREFIX"):
        resolve_policy("nothing")
    register_policy_resolver("fake", lambda rest: RecordingPolicy())
    assert isinstance(resolve_policy("fake:x"), RecordingPolicy)


def test_trial_dynamics_are_seeded() -> None:
    assert trial_dynamics(0, 1, 2) == trial_dynamics(0, 1, 2)
    assert trial_dynamics(0, 1, 2) != trial_dynamics(0, 1, 3)
    assert trial_dynamics(0, 0, 0, push=True).kick_interval > 0
    assert trial_dynamics(0, 0, 0, friction=0.5).friction == 0.5


def test_goal_and_schedule_trials_draw_apart() -> None:
    # Five paper goals and three schedules, 10 trials each, on one eval seed: no env seed or
    # dynamics draw is shared, so a schedule trial never replays a paper-suite trial.
    goal_seeds = {trial_seed(3, g, k) for g in range(5) for k in range(10)}
    schedule_seeds = {schedule_trial_seed(3, s, k) for s in range(3) for k in range(10)}
    assert len(goal_seeds) == 50 and len(schedule_seeds) == 30
    assert not goal_seeds & schedule_seeds
    assert schedule_trial_dynamics(3, 0, 0) != trial_dynamics(3, 0, 0)


def test_short_expert_evaluation() -> None:
    results = evaluate("expert:trot", SUITES["smoke"], trials=1, duration=5.0)
    (r,) = results
    assert r["stability_pct"] == 100.0
    assert r["ev_pct_mean"] < 15.0
    assert r["gait_share"].get("trot", 0.0) > 0.5
    assert "forward_0.5" in markdown_table("expert:trot", results)


def test_another_description_records_the_dynamics_it_applied() -> None:
    from sim import constants as consts
    from sim.randomization import DESCRIPTION_OWNED

    variant = str(consts.MODEL_XML.parent / "go1_variant_damped_soft.xml")
    drawn = trial_dynamics(0, 0, 0, False, None, None, False)
    assert any(getattr(drawn, k) != 1.0 for k in DESCRIPTION_OWNED)  # the draw perturbs them
    (own,) = evaluate("expert:trot", SUITES["smoke"], trials=1, duration=1.0)
    (other,) = evaluate("expert:trot", SUITES["smoke"], trials=1, duration=1.0, model=variant)
    assert own["per_trial"][0]["dynamics"] == {
        n: float(v) for n, v in zip(drawn.field_names(), drawn.to_array(), strict=True)
    }
    recorded = other["per_trial"][0]["dynamics"]
    assert all(recorded[k] == 1.0 for k in DESCRIPTION_OWNED)
    assert recorded["kp_scale"] == own["per_trial"][0]["dynamics"]["kp_scale"] != 1.0


def test_a_trials_sampling_noise_follows_from_its_seed_alone(tmp_path) -> None:
    # A diffusion policy's noise is keyed by the trial's seed: the same trial gives the same
    # plans whatever ran before it, and trials of other seeds draw other noise.
    from server.engine_policy import EnginePolicy
    from trainer.export import export_random_checkpoint

    policy = EnginePolicy.from_path(export_random_checkpoint(tmp_path / "t.onnx", config="tiny"))
    env = Go1Env()
    goal, dyn = np.array([0.3, 0.0, 0.27]), Dynamics.nominal()
    first = rollout(env, policy, goal, dyn, seed=7, max_time=0.4)
    other = rollout(env, policy, goal, dyn, seed=8, max_time=0.4)
    again = rollout(env, policy, goal, dyn, seed=7, max_time=0.4)
    np.testing.assert_array_equal(first.vx, again.vx)
    assert not np.array_equal(first.vx, other.vx)
    # The same inputs under two trial seeds: two noise draws, two plans.
    policy.reset(7)
    plan_7 = policy(
        np.zeros((policy.history, 30)),
        np.zeros((policy.history, 12)),
        goal[None].repeat(policy.history, 0),
    )
    policy.reset(9)
    plan_9 = policy(
        np.zeros((policy.history, 30)),
        np.zeros((policy.history, 12)),
        goal[None].repeat(policy.history, 0),
    )
    assert not np.array_equal(plan_7, plan_9)


def test_every_trial_of_every_suite_runs_its_own_env_seed() -> None:
    from sim.cli import EvalSettings
    from sim.evaluation.suites import SCHEDULES

    trials = EvalSettings.model_fields["trials"].metadata[-1].le  # the most eval accepts
    seen: set[int] = set()
    for seed in (0, 1, 2):
        for goals in SUITES.values():
            for g in range(len(goals)):
                seen.update(trial_seed(seed, g, k) for k in range(trials))
        for schedules in SCHEDULES.values():
            for si in range(len(schedules)):
                seen.update(schedule_trial_seed(seed, si, k) for k in range(trials))
    per_seed = max(len(v) for v in SUITES.values()) + max(len(v) for v in SCHEDULES.values())
    assert len(seen) == 3 * per_seed * trials


class CrouchingPolicy:
    """Asks for a deep crouch whenever it is asked: a policy that cannot stand. Counts its calls."""

    history = 4
    horizon = 3
    crouch = STAND_ACTION + np.tile([0.0, 0.35, -0.5], 4)

    def __init__(self) -> None:
        self.calls = 0

    def reset(self, seed: int | None = None) -> None:
        self.calls = 0

    def __call__(self, states, prev_actions, goals):
        self.calls += 1
        return np.tile(self.crouch, (self.horizon, 1))


def test_the_stand_hold_keeps_the_stand_a_policy_would_leave() -> None:
    """In the simulator, 2 s of stop goal: without the hold the robot crouches as the policy asks;
    with the hold after 0.5 s it is back on the stand pose, and the policy is still asked every
    tick (its history runs on as on the robot)."""
    env = Go1Env()
    policy = CrouchingPolicy()
    final: dict[str, np.ndarray] = {}

    def last_pose(env, obs) -> None:
        final["q"] = obs.joint_pos

    stop = np.array([0.0, 0.0, 0.27])
    settled = env.reset(seed=0, dynamics=Dynamics()).joint_pos  # standing on STAND_ACTION
    for after in (0.0, 0.5):
        stand = stand_hold_for(policy, after, env)
        trial = rollout(
            env, policy, stop, Dynamics(), seed=0, max_time=2.0, on_step=last_pose, stand_hold=stand
        )
        assert not trial.fell and len(trial.time) == 100
        assert policy.calls == 101  # the bootstrap at tick 0, then one request per tick
        off_stand = float(np.max(np.abs(final["q"] - settled)))
        if after == 0.0:
            assert stand is None and off_stand > 0.3
        else:
            assert stand.holds == 1 and off_stand < 0.02
    assert stand_hold_for(resolve_policy("expert:trot"), 0.5, env) is None  # experts stand alone
