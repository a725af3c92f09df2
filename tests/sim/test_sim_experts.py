"""Every registered expert walks 5 s on nominal dynamics, and its action is finite and folded;
it stands on a stop goal and walks again after it, and takes over a walking robot at its speed."""

from __future__ import annotations

import numpy as np
import pytest

from sim.env import Go1Env
from sim.experts import EXPERTS


@pytest.mark.parametrize("name", sorted(EXPERTS))
def test_expert_walks_five_seconds(name: str) -> None:
    env = Go1Env()
    expert = EXPERTS[name]()
    lo, hi = expert.goal_range.vx
    goal = np.array([min(max(0.4, lo), hi), 0.0, 0.27])
    assert expert.goal_range.contains(goal)
    env.reset(seed=0)
    expert.reset(env.truth())
    vx = []
    for tick in range(250):
        action = expert.act(env.truth(), goal)
        assert action.shape == (12,) and np.all(np.isfinite(action))
        obs = env.step(action)
        assert not obs.fallen, f"{name} fell at tick {tick}"
        if obs.time > 2.0:
            vx.append(obs.base_lin_vel_body[0])
    assert np.mean(vx) == pytest.approx(goal[0], rel=0.25)


def test_trot_and_pace_cover_the_walking_range() -> None:
    for name in ("trot", "pace"):
        r = EXPERTS[name]().goal_range
        assert r.vx[0] <= 0.3 and r.vx[1] >= 0.7
        assert r.yaw_rate[0] <= -0.3 and r.yaw_rate[1] >= 0.3


@pytest.mark.parametrize("name", ["trot", "pace"])
def test_stop_goal_stands_then_walks_again(name: str) -> None:
    env = Go1Env()
    expert = EXPERTS[name]()
    env.reset(seed=1)
    expert.reset(env.truth())
    walk, stop = np.array([0.5, 0.0, 0.27]), np.array([0.0, 0.0, 0.27])
    vx, contacts, standing = [], [], []
    for tick in range(400):
        goal = stop if 150 <= tick < 250 else walk
        obs = env.step(expert.act(env.truth(), goal))
        assert not obs.fallen, f"{name} fell at tick {tick}"
        vx.append(obs.base_lin_vel_body[0])
        contacts.append(obs.foot_contacts)
        standing.append(expert.standing)
    vx, contacts, standing = np.array(vx), np.array(contacts), np.array(standing)
    # It decelerates in its gait first (no stand at once), then holds all feet down and still.
    assert not standing[150:160].any() and standing[215:250].all()
    assert contacts[215:250].all() and np.abs(vx[215:250]).max() < 0.05
    # The next moving goal restarts the gait at once.
    assert not standing[250:].any()
    assert np.mean(vx[330:]) == pytest.approx(0.5, rel=0.2)


@pytest.mark.parametrize("name", ["trot", "pace"])
def test_take_over_keeps_a_walking_robot_at_speed(name: str) -> None:
    """A handover mid-stride: `take_over` carries on near the robot's speed, where `reset` (a start
    from the stand) slews its command from zero and brakes the robot almost to a stop first."""
    goal = np.array([0.5, 0.0, 0.27])

    def speeds_after_handover(method: str) -> np.ndarray:
        env = Go1Env()
        env.reset(seed=2)
        first = EXPERTS[name]()
        first.reset(env.truth())
        for _ in range(100):  # 2 s: walking at the goal's speed
            env.step(first.act(env.truth(), goal))
        second = EXPERTS[name]()
        getattr(second, method)(env.truth())
        vx = []
        for tick in range(50):
            obs = env.step(second.act(env.truth(), goal))
            assert not obs.fallen, f"{name} fell {tick} ticks after `{method}`"
            vx.append(obs.base_lin_vel_body[0])
        return np.array(vx)

    taken_over = speeds_after_handover("take_over")
    assert taken_over.min() > 0.2 and np.mean(taken_over) == pytest.approx(0.5, rel=0.2)
    assert speeds_after_handover("reset").min() < 0.1


@pytest.mark.parametrize("name", ["trot", "pace", "bound"])
def test_take_over_carries_on_the_stride_the_feet_are_in(name: str) -> None:
    """Handed a robot that an expert of the same gait was walking, `take_over` sets its clock near
    that expert's phase from the feet alone (a restart at the start phase is off by up to half a
    cycle, 0.26 on average here). The measured feet lag the plan by the PD's tracking: measured
    0.03-0.04 of a cycle on average, at most 0.04 / 0.075 / 0.095 for trot / pace / bound."""
    goal = np.array([0.5, 0.0, 0.27])
    env = Go1Env()
    env.reset(seed=1)
    walking = EXPERTS[name]()
    walking.reset(env.truth())
    errors = []
    for tick in range(130):
        env.step(walking.act(env.truth(), goal))
        if tick >= 100:
            successor = EXPERTS[name]()
            successor.take_over(env.truth())
            gap = abs(successor.clock.phase - walking.clock.phase)
            errors.append(min(gap, 1.0 - gap))
    assert np.mean(errors) < 0.06 and np.max(errors) < 0.15, np.round(errors, 3)
