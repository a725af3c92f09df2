"""Forged goals, forged inference replies (issue 18) and a bad history length in a checkpoint's
info: the robot ignores all of them.

The attacker is any session on the robot's Zenoh network (no access control in these tests,
which is the worst case the robot itself must survive): it publishes goals out of the
checkpoint's ranges or replays old ones, and answers inference queries as a server.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pytest

from protocol.codec import encode
from protocol.keys import KeySpace
from protocol.messages import Goal, InferenceReply, InferenceRequest
from protocol.session import ZenohConfig, open_session
from robot_client.checkpoint_history import parse_history
from robot_client.config import RobotClientConfig
from robot_client.goal_gate import GoalGate, parse_goal_ranges
from robot_client.loop import RobotClient
from robot_client.transport import INFO_MIN_INTERVAL_S, UNTRUSTED, ZenohTransport
from tests.support.scripted_policy import ScriptedPolicy
from tests.support.waiting import wait_until

KEYS = KeySpace()
WALK = {"vx": (0.0, 0.8), "yaw_rate": (-0.5, 0.5), "height": (0.2, 0.32)}


def test_gate_refuses_out_of_range_and_replayed_goals() -> None:
    gate = GoalGate()
    gate.set_ranges("walk", WALK)
    assert gate.offer(Goal("go1", 0.5, 0.0, 0.27, seq=3))
    assert not gate.offer(Goal("go1", 3.0, 0.0, 0.27, seq=4))  # the forged vx 3.0
    assert not gate.offer(Goal("go1", 0.6, 0.0, 0.27, seq=3))  # a replay of seq 3
    assert not gate.offer(Goal("go1", 0.6, 0.0, 0.27, seq=2))  # an older one
    assert not gate.offer(Goal("go1", float("nan"), 0.0, 0.27, seq=9))
    assert gate.get().vx == 0.5 and gate.rejected == 4
    assert gate.offer(Goal("go1", 0.7, 0.0, 0.27, seq=5))


def test_gate_holds_goals_until_it_knows_the_ranges_and_clamps_on_a_swap() -> None:
    gate = GoalGate()
    assert not gate.offer(Goal("go1", 5.0, 0.0, 0.27, seq=1))  # past the protocol's limits
    assert gate.offer(Goal("go1", 0.9, 0.0, 0.27, seq=2))
    assert gate.get() is None  # held: the checkpoint's ranges are not known yet
    gate.set_ranges("walk", WALK)
    assert gate.get() is None and gate.rejected == 2  # 0.9 does not fit 0..0.8
    assert gate.offer(Goal("go1", 0.8, 0.4, 0.27, seq=3))
    gate.set_ranges("slow", {**WALK, "vx": (0.0, 0.5), "yaw_rate": (-0.2, 0.2)})
    assert (gate.get().vx, gate.get().yaw_rate) == (0.5, 0.2)


def test_goal_ranges_are_parsed_strictly() -> None:
    good = {"goal_ranges": {"vx": [0, 0.8], "yaw_rate": [-0.5, 0.5], "height": [0.2, 0.32]}}
    assert parse_goal_ranges(good) == {"vx": (0.0, 0.8), **{k: WALK[k] for k in WALK if k != "vx"}}
    for bad in (
        {},
        {"goal_ranges": {"vx": [0, 0.8]}},
        {"goal_ranges": {**good["goal_ranges"], "vx": [1.0, 0.0]}},
        {"goal_ranges": {**good["goal_ranges"], "vx": ["0", 1]}},
        {"goal_ranges": {**good["goal_ranges"], "vx": [0, float("inf")]}},
        {"goal_ranges": {**good["goal_ranges"], "vx": [0, 50.0]}},  # past the protocol's limits
    ):
        assert parse_goal_ranges(bad) is None, bad


@pytest.mark.parametrize("good", [1, 4, 64])
def test_history_is_parsed_strictly(good: int) -> None:
    assert parse_history({"history": good}) == good
    for bad in ({}, {"history": 0}, {"history": 65}, {"history": "4"}, {"history": 4.0}):
        assert parse_history(bad) is None, bad
    assert parse_history({"history": True}) is None and parse_history(None) is None


def test_a_bad_history_in_checkpoint_info_is_ignored_with_a_warning(
    scripted_policy, zenoh_connector, caplog
) -> None:
    policy: ScriptedPolicy = scripted_policy()
    policy.history = 65  # past MAX_HISTORY: no request could carry it
    config = RobotClientConfig(zenoh=zenoh_connector, lockstep=True, history=8, startup_wait=5.0)
    with caplog.at_level(logging.WARNING), RobotClient(config) as client:
        assert wait_until(lambda: client.transport.goals.ranges is not None), "no info arrived"
        summary = client.run(ticks=10)
        assert client.transport.checkpoint_history.get() is None and client.request_history == 8
    assert {r.states.shape[0] for r in policy.requests} == {8}
    assert not summary.errors and summary.accepted >= 9
    warnings = [r for r in caplog.records if "names no valid history" in r.getMessage()]
    assert len(warnings) == 1 and "65" in warnings[0].getMessage()


def test_checkpoint_info_queries_are_rate_limited_when_its_h_is_unusable(
    scripted_policy, zenoh_connector
) -> None:
    # Every request draws MODEL_MISMATCH and the info names an h no request can carry: each error
    # would ask for the info again, 50 times a second per robot, without the rate limit.
    policy: ScriptedPolicy = scripted_policy(script=lambda _req: "model_mismatch")
    policy.history = 65
    config = RobotClientConfig(zenoh=zenoh_connector, lockstep=True, history=8, startup_wait=5.0)
    with RobotClient(config) as client:
        assert wait_until(lambda: policy.info_queries >= 1), "no info query arrived"
        started = time.monotonic()
        summary = client.run(ticks=40)
        elapsed = time.monotonic() - started
    assert sum(summary.errors.values()) >= 30, summary.errors  # the errors that trigger re-asking
    assert INFO_MIN_INTERVAL_S >= 0.25  # a limit that lets through 4 queries/s at most
    allowed = 2 + int(elapsed / INFO_MIN_INTERVAL_S)
    assert policy.info_queries <= allowed, (policy.info_queries, elapsed)


def test_forged_goals_on_the_network_are_ignored(scripted_policy, zenoh_connector) -> None:
    policy: ScriptedPolicy = scripted_policy()
    policy.goal_ranges = {"vx": [0.0, 0.8], "yaw_rate": [-0.5, 0.5], "height": [0.2, 0.32]}
    with (
        open_session(zenoh_connector) as attacker,
        ZenohTransport(zenoh_connector, KEYS, "go1") as robot,
    ):
        assert wait_until(lambda: robot.goals.ranges is not None), "ranges never arrived"
        policy.session.put(KEYS.goal("go1"), encode(Goal("go1", 0.4, 0.0, 0.27, seq=7)))
        assert wait_until(lambda: robot.goals.get() is not None)
        attacker.put(KEYS.goal("go1"), encode(Goal("go1", 3.0, 0.0, 0.27, seq=8)))  # too fast
        attacker.put(KEYS.goal("go1"), encode(Goal("go1", 0.1, 0.0, 0.27, seq=7)))  # replayed
        assert wait_until(lambda: robot.goals.rejected == 2)
        assert robot.goals.get().vx == 0.4


def _request(seq: int) -> InferenceRequest:
    now = time.time()
    return InferenceRequest(
        robot_id="go1",
        seq=seq,
        tick=seq,
        sent_at=now,
        deadline=now + 5,
        states=np.zeros((8, 30), np.float32),
        actions=np.zeros((8, 12), np.float32),
        goals=np.zeros((8, 3), np.float32),
    )


def _rogue(session, server_id: str):  # type: ignore[no-untyped-def]
    def answer(query) -> None:  # type: ignore[no-untyped-def]
        reply = InferenceReply(
            robot_id="go1",
            seq=1,
            tick=1,
            actions=np.full((4, 12), 9.0, np.float32),  # joint targets far off their limits
            checkpoint_id="rogue",
            server_id=server_id,
            queue_ms=0.0,
            infer_ms=0.0,
            batch_size=1,
        )
        query.reply(query.key_expr, encode(reply))

    return session.declare_queryable(KEYS.infer_all(), answer)


def _answers(robot: ZenohTransport, seq: int) -> list:  # type: ignore[type-arg]
    robot.request(_request(seq), timeout=2.0)
    robot.inbox.wait_for(seq, 4.0)
    return [r for r in robot.inbox.drain() if r.request_seq == seq]


def test_replies_from_a_server_without_a_token_are_ignored(
    zenoh_listener: ZenohConfig, zenoh_connector: ZenohConfig
) -> None:
    with (
        open_session(zenoh_listener) as attacker,
        ZenohTransport(zenoh_connector, KEYS, "go1") as robot,
    ):
        queryable = _rogue(attacker, "rogue")
        assert robot.wait_for_policy(5.0)
        answers = _answers(robot, 1)
        assert answers and all(a.reply is None and a.error_code == UNTRUSTED for a in answers)
        assert robot.untrusted_replies >= 1
        queryable.undeclare()


def test_configured_server_ids_exclude_every_other(
    zenoh_listener: ZenohConfig, zenoh_connector: ZenohConfig
) -> None:
    # The rogue even holds a server liveliness token; the robot trusts only `srv-a`.
    with (
        open_session(zenoh_listener) as attacker,
        ZenohTransport(zenoh_connector, KEYS, "go1", trusted_servers=("srv-a",)) as robot,
    ):
        token = attacker.liveliness().declare_token(KEYS.server_alive("rogue"))
        queryable = _rogue(attacker, "rogue")
        assert robot.wait_for_policy(5.0)
        answers = _answers(robot, 1)
        assert answers and all(a.error_code == UNTRUSTED for a in answers)
        queryable.undeclare()
        token.undeclare()


def test_replies_from_a_live_server_are_taken(
    zenoh_listener: ZenohConfig, zenoh_connector: ZenohConfig
) -> None:
    with (
        open_session(zenoh_listener) as server,
        ZenohTransport(zenoh_connector, KEYS, "go1") as robot,
    ):
        token = server.liveliness().declare_token(KEYS.server_alive("srv-a"))
        queryable = _rogue(server, "srv-a")
        assert robot.wait_for_policy(5.0)
        assert wait_until(lambda: robot.trust.trusts("srv-a"))
        answers = _answers(robot, 1)
        assert any(a.reply is not None and a.reply.server_id == "srv-a" for a in answers)
        queryable.undeclare()
        token.undeclare()
        assert wait_until(lambda: not robot.trust.trusts("srv-a"))  # the token went: so does trust
