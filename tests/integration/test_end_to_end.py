"""The product end to end: server and robot in separate processes over Zenoh on loopback, with the
shipped checkpoint. The server is a `diffuseloco serve` subprocess; the robot runs in this process.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from server.process import http_json
from tests.support.robot_harness import assert_back_on_the_policy

CONTROL_DT = 0.02


def _robot_config(server, **overrides) -> RobotClientConfig:
    meta = server.status["active_checkpoint"]["metadata"]
    fields = dict(
        robot_id="go1-e2e",
        zenoh=ZenohConfig(connect=(server.zenoh_listen,)),
        history=int(meta["history"]),
        default_goal=(0.0, 0.0, float(meta["default_goal"]["height"])),
        startup_wait=30.0,
        reply_timeout=10.0,
        stand_after=0.0,  # the plans under the stop goal, not the robot's stand hold
    )
    fields.update(overrides)
    return RobotClientConfig(**fields)


def _set_goal(server, robot_id: str, client: RobotClient, vx: float) -> None:
    meta = server.status["active_checkpoint"]["metadata"]
    goal = {"vx": vx, "yaw_rate": 0.0, "height": float(meta["default_goal"]["height"])}
    code, body = http_json(
        "PUT", f"{server.url}/robots/{robot_id}/goal", token=server.token, body=goal
    )
    assert code == 200, body
    deadline = time.monotonic() + 10.0
    while client.transport.goals.get() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert client.transport.goals.get() is not None, "the goal never reached the robot"


def test_walks_at_half_a_metre_per_second_in_lockstep(shipped_server) -> None:
    config = _robot_config(shipped_server, lockstep=True)
    with RobotClient(config) as client:
        _set_goal(shipped_server, config.robot_id, client, vx=0.5)
        summary = client.run(duration=10.0)
    assert summary.falls == 0
    assert not summary.errors, summary.errors
    records = [r for r in summary.records if r.tick * CONTROL_DT >= 3.0]  # steady part
    vx = float(np.mean([r.base_lin_vel[0] for r in records]))
    assert abs(vx - 0.5) <= 0.25 * 0.5, f"mean forward velocity {vx:.3f} m/s for a 0.5 m/s goal"
    assert all(r.mode == "policy" for r in summary.records if r.tick > 0)


def test_server_killed_for_a_second_then_restarted(shipped_server) -> None:
    """Real time: the robot rides out the outage in plan-buffer then safe mode, and recovers."""
    config = _robot_config(shipped_server, lockstep=False, reply_timeout=0.5)
    result = {}
    stop = threading.Event()
    with RobotClient(config) as client:
        _set_goal(shipped_server, config.robot_id, client, vx=0.3)
        runner = threading.Thread(target=lambda: result.update(s=client.run(stop=stop)))
        runner.start()
        time.sleep(4.0)
        shipped_server.kill()
        time.sleep(1.0)
        shipped_server.start(
            ready_timeout=120.0
        )  # same directory and ports: the same active checkpoint
        # The run ends a fixed time after the new server is ready, however long its start took
        # on a loaded machine, so the recovery is always given the same chance to show.
        time.sleep(6.0)
        stop.set()
        runner.join(timeout=120.0)
    summary = result["s"]
    modes = [r.mode for r in summary.records]
    assert summary.falls == 0
    assert "plan_buffer" in modes and "safe" in modes
    first_safe = modes.index("safe")
    assert "policy" in modes[first_safe:], "the robot never returned to the policy"
    assert_back_on_the_policy(modes)
    # Never a plan row applied to a tick it was not made for.
    for r in summary.records:
        if r.plan_tick >= 0:
            assert r.plan_index == r.tick - r.plan_tick and 0 <= r.plan_index < 4
