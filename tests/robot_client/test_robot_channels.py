"""Goal, state, telemetry and liveliness channels, the recorder, and riding out a server outage."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from protocol.codec import decode, encode
from protocol.keys import KeySpace
from protocol.messages import Goal, RobotMode, RobotState, Telemetry
from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from robot_client.recorder import record
from tests.support.robot_harness import assert_back_on_the_policy
from tests.support.scripted_policy import ScriptedPolicy
from tests.support.waiting import wait_until

KEYS = KeySpace()


def robot_config(zenoh: ZenohConfig, **kwargs) -> RobotClientConfig:
    kwargs.setdefault("stand_after", 0.0)  # these robots follow the plans under the stop goal
    return RobotClientConfig(robot_id="go1", zenoh=zenoh, startup_wait=5.0, **kwargs)


def test_goals_enter_the_history_and_default_to_standing(scripted_policy, zenoh_connector) -> None:
    policy = scripted_policy()
    config = robot_config(zenoh_connector, lockstep=True, default_goal=(0.0, 0.0, 0.26))
    with RobotClient(config) as client:
        first = client.run(ticks=5)
        assert all(np.allclose(r.goal, [0.0, 0.0, 0.26]) for r in first.records)
        pub = policy.session  # the control surface's side of the network
        pub.put(KEYS.goal("go1"), encode(Goal("other", 0.9, 0.0, 0.27)))  # not this robot's
        pub.put(KEYS.goal("go1"), b"garbage")
        pub.put(KEYS.goal("go1"), encode(Goal("go1", 0.4, -0.2, 0.28, seq=1)))
        assert wait_until(lambda: client.transport.goals.get() is not None)
        second = client.run(ticks=10)
    np.testing.assert_allclose(second.records[-1].goal, [0.4, -0.2, 0.28], rtol=1e-6)
    assert client.transport.goals.rejected == 2
    last = max(policy.requests, key=lambda r: r.seq)
    np.testing.assert_allclose(last.goals[-1], [0.4, -0.2, 0.28], rtol=1e-6)


def test_heading_hold_corrects_the_yaw_rate_asked_and_owes_nothing_after_safe(
    scripted_policy, zenoh_connector
) -> None:
    """The scripted plans do not turn the robot, so with the hold on the heading owed to a turn
    goal grows and the requests ask for more yaw rate, while records keep the goal as set. Replies
    then stop for 20 ticks (the robot stands in SAFE); after that the requests ask for the goal's
    yaw rate again, not for the heading lost while standing."""
    script = lambda req: "drop" if 250 <= req.tick < 270 else "reply"  # noqa: E731
    policy = scripted_policy(script=script)
    asked: dict[float, dict[int, float]] = {}
    config = robot_config(
        zenoh_connector, lockstep=True, reply_timeout=0.05, default_goal=(0.0, -0.2, 0.27)
    )
    for gain in (0.0, 1.0):
        before = len(policy.requests)
        with RobotClient(replace(config, heading_gain=gain)) as client:
            summary = client.run(ticks=300)
        assert all(np.allclose(r.goal, [0.0, -0.2, 0.27]) for r in summary.records)
        asked[gain] = {r.tick: float(r.goals[-1][1]) for r in policy.requests[before:]}
    np.testing.assert_allclose(list(asked[0.0].values()), -0.2, rtol=1e-6)
    held = asked[1.0]
    assert held[240] == pytest.approx(-0.2 - 0.15, abs=1e-6)  # 2.8 s owed at 0.2 rad/s, bounded
    safe = [r.tick for r in summary.records if r.mode == RobotMode.SAFE.value and r.tick > 0]
    assert safe and min(safe) >= 250, safe
    assert held[max(safe) + 2] == pytest.approx(-0.2, abs=1e-6), held


def test_state_telemetry_and_liveliness_are_published(scripted_policy, zenoh_connector) -> None:
    policy = scripted_policy()
    states: list[RobotState] = []
    telemetry: list[Telemetry] = []
    session = policy.session
    subs = [
        session.declare_subscriber(
            KEYS.state("go1"),
            lambda s: states.append(decode(s.payload.to_bytes(), expect=RobotState)),
        ),
        session.declare_subscriber(
            KEYS.telemetry("go1"),
            lambda s: telemetry.append(decode(s.payload.to_bytes(), expect=Telemetry)),
        ),
    ]
    with RobotClient(robot_config(zenoh_connector, lockstep=True)) as client:
        assert wait_until(
            lambda: any(True for _ in session.liveliness().get(KEYS.robots_alive(), timeout=1.0))
        )
        time.sleep(0.3)  # let the subscribers' routes settle before publishing
        summary = client.run(ticks=30)
    assert wait_until(lambda: len(states) >= 30 and len(telemetry) >= 30)
    for sub in subs:
        sub.undeclare()
    assert [m.tick for m in states] == list(range(30))
    assert {m.episode for m in states} == {0}
    for msg, rec in zip(states, summary.records, strict=True):
        np.testing.assert_array_equal(msg.state, rec.state)
        np.testing.assert_allclose(msg.action, rec.action, rtol=1e-6)
    assert [m.mode for m in telemetry] == [r.mode for r in summary.records]
    assert telemetry[0].mode == RobotMode.SAFE.value and telemetry[1].checkpoint_id == "scripted"
    assert telemetry[-1].latency_ms > 0 and telemetry[-1].mode_changes["policy"] == 1
    assert len(telemetry[-1].contacts) == 4 and not telemetry[-1].fallen
    np.testing.assert_allclose(
        telemetry[5].base_lin_vel, summary.records[5].base_lin_vel, atol=1e-6
    )
    # the pose the page draws: the trunk stands near 0.27 m, unit quaternion, joints near home
    last = telemetry[-1]
    assert 0.15 < last.base_pos[2] < 0.4 and abs(np.linalg.norm(last.base_quat) - 1) < 1e-5
    np.testing.assert_allclose(last.joint_pos, summary.records[-1].state[:12], atol=0.2)
    assert last.gait == "" and len(telemetry) < 50  # no full one-second window yet


def test_recorder_writes_a_readable_dataset(
    scripted_policy, zenoh_listener, zenoh_connector, tmp_path
):
    from sim.dataset import LocomotionDataset

    scripted_policy()
    out = tmp_path / "recorded.zarr"
    stop = threading.Event()
    result: dict = {}
    thread = threading.Thread(
        target=lambda: result.update(record(zenoh_connector, out, stop=stop)), daemon=True
    )
    thread.start()
    config = robot_config(zenoh_connector, lockstep=True, episode_ticks=20)
    with RobotClient(config) as client:
        time.sleep(0.8)  # the recorder's subscription must reach the robot first
        summary = client.run(ticks=60)
        time.sleep(0.3)
    stop.set()
    thread.join(10.0)
    assert result["episodes"] == 3 and result["transitions"] == 60
    ds = LocomotionDataset(out)
    np.testing.assert_array_equal(ds.episode_ends, [20, 40, 60])
    np.testing.assert_array_equal(ds.array("state"), np.stack([r.state for r in summary.records]))
    np.testing.assert_allclose(
        ds.array("action"), np.stack([r.action for r in summary.records]), rtol=1e-6
    )
    assert ds.array("foot_contacts").shape == (60, 4) and ds.array("foot_contacts").any()
    assert ds.attrs["expert_names"] == ["robot:go1"] and ds.attrs["dynamics_known"] is False
    # The keys the recorder wrote before the layout had one owner (format diffuseloco-replay-v1).
    assert set(ds.attrs) == {
        "expert_names", "stand_action", "pd_gains", "action_mode", "state_layout", "goal_fields",
        "goal_ranges", "default_goal", "control_dt", "format", "source", "dynamics_known",
        "robot_episodes",
    }  # fmt: skip
    assert ds.meta.robot_episodes[0][0] == "go1" and ds.meta.source == "recorded"


def test_rides_out_a_server_outage_and_recovers(zenoh_listener, zenoh_connector) -> None:
    policy = ScriptedPolicy(zenoh_listener)
    config = robot_config(zenoh_connector)
    result = {}
    with RobotClient(config) as client:
        thread = threading.Thread(
            target=lambda: result.update(s=client.run(ticks=250)), daemon=True
        )
        thread.start()
        time.sleep(1.0)
        policy.close()  # the server and its Zenoh session go away
        time.sleep(1.0)
        policy = ScriptedPolicy(zenoh_listener)  # and come back on the same endpoint
        thread.join(15.0)
    policy.close()
    modes = [r.mode for r in result["s"].records]
    outage = modes[50:100]
    assert RobotMode.SAFE.value in outage
    first_safe = 50 + outage.index(RobotMode.SAFE.value)
    assert RobotMode.POLICY.value in modes[first_safe:], (
        "did not recover after the server came back"
    )
    assert_back_on_the_policy(modes)


def test_client_mode_waits_for_its_router_and_survives_a_router_restart(zenoh_endpoint) -> None:
    import zenoh

    router_config = ZenohConfig(mode="router", listen=(zenoh_endpoint,))
    client_config = ZenohConfig(mode="client", connect=(zenoh_endpoint,))
    made: dict = {}
    # The robot starts before any router exists: its session keeps trying to open.
    opener = threading.Thread(
        target=lambda: made.update(c=RobotClient(robot_config(client_config))), daemon=True
    )
    opener.start()
    time.sleep(0.5)
    router = zenoh.open(router_config.to_zenoh())
    policy = ScriptedPolicy(client_config)
    opener.join(10.0)
    client = made["c"]
    result: dict = {}
    try:
        thread = threading.Thread(
            target=lambda: result.update(s=client.run(ticks=250)), daemon=True
        )
        thread.start()
        time.sleep(1.5)
        router.close()  # the whole network goes away ...
        time.sleep(0.8)
        router = zenoh.open(router_config.to_zenoh())  # ... and comes back
        thread.join(15.0)
    finally:
        client.close()
        policy.close()
        router.close()
    modes = [r.mode for r in result["s"].records]
    assert RobotMode.SAFE.value in modes[60:140]
    assert_back_on_the_policy(modes)


def test_the_stand_hold_takes_a_lasting_stop_and_hands_back_to_the_policy(
    scripted_policy, zenoh_connector
) -> None:
    """Stop goal from the start, `stand_after` 0.2 s: the robot follows the plans for 0.2 s, then
    holds its stand (mode STAND) while it keeps asking; a goal sent at request tick 70 hands the
    robot back to the plans one tick after it arrives, the plan's own action from that tick on."""
    sent = threading.Event()

    def script(req) -> str:
        if req.tick == 70 and not sent.is_set():
            sent.set()
            policy.session.put(KEYS.goal("go1"), encode(Goal("go1", 0.3, 0.0, 0.27, seq=1)))
        return "reply"

    policy = scripted_policy(script=script)
    config = robot_config(zenoh_connector, lockstep=True, stand_after=0.2)
    with RobotClient(config) as client:
        summary = client.run(ticks=130)
    records = summary.records
    modes = [r.mode for r in records]
    first = modes.index(RobotMode.STAND.value)
    moving = next(i for i, r in enumerate(records) if r.goal[0] > 0.0)
    assert 9 <= first <= 11 and set(modes[1:first]) == {RobotMode.POLICY.value}, modes
    assert set(modes[first : moving + 1]) == {RobotMode.STAND.value}, modes
    assert modes[moving + 1] != RobotMode.STAND.value
    assert_back_on_the_policy(modes)
    stand = np.asarray(client.stand_action)
    assert moving - first > 40
    for r in records[first + 30 : moving]:  # settled on the stand pose, no plan behind it
        assert r.plan_seq == -1 and r.plan_action is None
        np.testing.assert_allclose(r.action, stand, atol=0.02)
    for r in records[moving + 1 : moving + 8]:  # no blend from the hold's target
        assert r.plan_action is not None
        np.testing.assert_allclose(r.action, r.plan_action, rtol=1e-6)
    asked = {r.tick for r in policy.requests}
    assert set(range(1, 130)) <= asked  # the robot kept asking while it held the stand
    assert summary.mode_changes[RobotMode.STAND.value] == 1
