"""The robot loop over real Zenoh against a scripted queryable: timing faults, modes, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.messages import RobotMode
from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from robot_client.modes import SafetyConfig
from robot_client.records import RunSummary
from tests.support.scripted_policy import CODE_MOD, decode_codes


def robot_config(zenoh: ZenohConfig, **kwargs) -> RobotClientConfig:
    kwargs.setdefault("stand_after", 0.0)  # these robots follow the plans under the stop goal
    return RobotClientConfig(robot_id="go1", zenoh=zenoh, startup_wait=5.0, **kwargs)


def assert_actions_come_from_covering_plans(summary: RunSummary) -> None:
    for rec in summary.records:
        if rec.plan_action is None:
            assert rec.mode == RobotMode.SAFE.value
            continue
        # The row applied was predicted for this very tick, by the plan it claims.
        target, start = decode_codes(rec.plan_action)
        assert target == rec.tick % CODE_MOD, rec
        assert start == rec.plan_tick % CODE_MOD, rec
        assert rec.plan_tick + rec.plan_index == rec.tick
        assert 0 <= rec.plan_index < 4
        if rec.blend == 1.0:
            np.testing.assert_array_equal(rec.action, rec.plan_action)


def transitions(summary: RunSummary) -> int:
    count, prev = 0, None
    for rec in summary.records:
        if rec.tick == 0:
            prev = rec.mode  # start-up SAFE is not a change
            continue
        count += rec.mode != prev
        prev = rec.mode
    return count


def fault_script(req) -> object:
    phase = req.tick % 25
    if 8 <= phase <= 13:
        return "drop"  # 6 in a row: 3 ticks of plan buffer, then SAFE
    if phase == 18:
        return 0.045  # arrives two periods late
    if phase == 21:
        return "duplicate"
    if phase == 23:
        return "error"
    if phase == 24:
        return "wrong_tick"
    return "reply"


def test_real_time_faults_fall_back_and_recover(scripted_policy, zenoh_connector) -> None:
    policy = scripted_policy(script=fault_script)
    with RobotClient(robot_config(zenoh_connector)) as client:
        summary = client.run(ticks=150)
    assert_actions_come_from_covering_plans(summary)
    by_tick = {r.tick: r for r in summary.records}
    for tick, what in policy.actions_sent.items():
        if what in ("drop", "error", "wrong_tick", "0.045") and tick in by_tick:
            assert by_tick[tick].mode != RobotMode.POLICY.value, (tick, what)
    modes = [r.mode for r in summary.records]
    assert RobotMode.PLAN_BUFFER.value in modes and RobotMode.SAFE.value in modes
    last_safe = max(i for i, m in enumerate(modes) if m == RobotMode.SAFE.value)
    assert RobotMode.POLICY.value in modes[last_safe:], "never recovered from SAFE"
    assert summary.dropped.get("duplicate", 0) >= 1
    assert summary.dropped.get("mismatched", 0) >= 1
    assert summary.errors.get("overloaded", 0) >= 1
    assert summary.deadline_misses == sum(r.deadline_miss for r in summary.records)
    assert sum(summary.mode_changes.values()) == transitions(summary)
    assert summary.falls == 0


def test_lockstep_modes_are_exact(scripted_policy, zenoh_connector) -> None:
    scripted_policy(script=lambda req: "drop" if 5 <= req.tick <= 10 else "reply")
    # A 5-tick exit blend (the default is none: the plan's own action from the first fresh plan).
    config = robot_config(
        zenoh_connector, lockstep=True, reply_timeout=2.0, safety=SafetyConfig(reentry_ticks=5)
    )
    with RobotClient(config) as client:
        summary = client.run(ticks=20)
    letters = "".join(
        {"policy": "P", "plan_buffer": "B", "safe": "S"}[r.mode] for r in summary.records
    )
    assert letters == "SPPPP" + "BBB" + "SSS" + "PPPPPPPPP"
    assert [r.blend for r in summary.records[11:14]] == pytest.approx([1 / 6, 2 / 6, 3 / 6])
    assert summary.deadline_misses == 6
    assert_actions_come_from_covering_plans(summary)


def test_lockstep_is_deterministic(scripted_policy, zenoh_connector) -> None:
    scripted_policy(script=lambda req: "drop" if req.tick % 17 == 3 else "reply")
    runs = []
    for _ in range(2):
        config = robot_config(zenoh_connector, lockstep=True, seed=7, randomize=True)
        with RobotClient(config) as client:
            runs.append(client.run(ticks=60))
    a, b = runs
    assert [r.mode for r in a.records] == [r.mode for r in b.records]
    np.testing.assert_array_equal(
        np.stack([r.state for r in a.records]), np.stack([r.state for r in b.records])
    )
    np.testing.assert_array_equal(
        np.stack([r.action for r in a.records]), np.stack([r.action for r in b.records])
    )


def test_requests_carry_the_history_contract(scripted_policy, zenoh_connector) -> None:
    policy = scripted_policy()
    policy.history = 5  # the robot's setting and the checkpoint agree
    with RobotClient(robot_config(zenoh_connector, lockstep=True, history=5)) as client:
        summary = client.run(ticks=12)
    reqs = {r.tick: r for r in policy.requests}
    recs = summary.records
    # Sent at tick t-1 for tick t, with tokens k = t-5 .. t-1 = (s_k, a_{k-1}); padded with token 0.
    r1 = reqs[1]
    assert r1.states.shape == (5, 30)
    np.testing.assert_array_equal(r1.states, np.tile(recs[0].state, (5, 1)))
    np.testing.assert_allclose(r1.actions[-1], client.stand_action, rtol=1e-6)
    r10 = reqs[10]
    np.testing.assert_array_equal(r10.states[-1], recs[9].state)
    np.testing.assert_allclose(r10.actions[-1], recs[8].action, rtol=1e-6)  # a_{k-1} with k = 9
    np.testing.assert_array_equal(r10.states[0], recs[5].state)
    assert all(r.seq == i + 1 for i, r in enumerate(sorted(policy.requests, key=lambda r: r.seq)))
    assert r10.deadline > r10.sent_at


class _FallsOnce:
    """Go1Env that reports a fall at tick `at` of the first episode (to test the reset path)."""

    def __init__(self, at: int) -> None:
        from sim.env import Go1Env

        self._env, self._at, self._done = Go1Env(), at, False

    def __getattr__(self, name: str):
        return getattr(self._env, name)

    def reset(self, *args, **kwargs):
        return self._env.reset(*args, **kwargs)

    def step(self, action):
        obs = self._env.step(action)
        if not self._done and obs.tick == self._at:
            self._done = True
            obs.fallen = True
        return obs


def test_fall_resets_into_a_new_episode(scripted_policy, zenoh_connector) -> None:
    scripted_policy()
    config = robot_config(zenoh_connector, lockstep=True)
    with RobotClient(config, env=_FallsOnce(at=10)) as client:
        summary = client.run(ticks=30)
    assert summary.falls == 1 and summary.episodes == 2
    episodes = [r.episode for r in summary.records]
    assert episodes == [0] * 10 + [1] * 20
    assert [r.tick for r in summary.records[10:13]] == [0, 1, 2]
    assert summary.records[10].mode == RobotMode.SAFE.value  # start-up of the new episode
    assert summary.records[11].mode == RobotMode.POLICY.value


def test_episode_dynamics_and_env_noise_are_drawn_apart() -> None:
    # Seeded alike, the env's first kick-timing draw equalled the draw that switched kicks on.
    from robot_client.loop import episode_randomness

    firsts = []
    for seed in range(400):
        dynamics_rng, env_seed = episode_randomness(seed)
        again_rng, again_seed = episode_randomness(seed)
        assert env_seed == again_seed and dynamics_rng.random() == again_rng.random()
        firsts.append(
            (episode_randomness(seed)[0].random(), np.random.default_rng(env_seed).random())
        )
    dyn, env = np.array(firsts).T
    assert abs(np.corrcoef(dyn, env)[0, 1]) < 0.2
