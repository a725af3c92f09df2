"""Faults with a real-time simulated robot on the wire: the server SIGKILLed and restarted, the
Zenoh router restarted, a server slower than the deadline, and checkpoint swaps during a burst.

For each: what the robot did (ticks per mode, the longest fallback), that no action was applied
to a tick its plan was not made for and no request was answered twice (the robot's ledger, see
tests/support/robot_harness.py), and that the server's state is intact afterwards. The
checkpoints are random (untrained): the robot falls and restarts episodes, which is reported,
not judged.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import zenoh

from protocol.session import ZenohConfig
from tests.support.robot_harness import InstrumentedRobot, assert_back_on_the_policy
from tests.support.servers import auth
from tests.support.stream_process import StreamProcess

GOAL = {"vx": 0.4, "yaw_rate": 0.1, "height": 0.27}


def _assert_sound(audit: Any) -> None:
    assert audit.wrong_tick == 0, audit.problems
    assert audit.answered_twice == 0
    assert audit.dropped.get("duplicate", 0) == 0 and audit.dropped.get("mismatched", 0) == 0


def test_server_sigkill_and_restart(server_process: Any, zenoh_endpoint: str, report: Any) -> None:
    """`diffuseloco serve` is SIGKILLed mid-run and restarted on the same checkpoint dir: the robot
    falls back (PLAN_BUFFER, then SAFE), recovers to POLICY on the new process, and the active
    checkpoint chosen before the crash (b.onnx, not the --checkpoint a.onnx) is still active."""
    server = server_process().start()
    with httpx.Client(base_url=server.url, timeout=60) as http:
        b_id = http.post("/checkpoints/b.onnx/activate", headers=auth()).json()["checkpoint_id"]
        robot = InstrumentedRobot(ZenohConfig(mode="peer", connect=(zenoh_endpoint,))).start()
        try:
            robot.wait_policy_ticks(50)
            assert http.put("/robots/go1/goal", json=GOAL, headers=auth()).status_code == 200
            robot.wait_policy_ticks(25, after=len(robot.records))
            killed_at = len(robot.records)
            server.kill()
            time.sleep(1.0)
            server.start()
            restarted_at = len(robot.records)
            robot.wait_policy_ticks(100, after=restarted_at)
        finally:
            summary = robot.stop()
        status = http.get("/status").json()
        goal_after = http.get("/robots/go1/goal")
    audit = robot.audit()
    _assert_sound(audit)
    outage = summary.records[killed_at:restarted_at]
    assert {r.mode for r in outage} >= {"safe"}, "the robot never fell back during the outage"
    assert_back_on_the_policy([r.mode for r in summary.records[-20:] if r.tick > 0])
    assert status["active_checkpoint"]["name"] == "b.onnx"
    assert status["active_checkpoint"]["checkpoint_id"] == b_id
    assert summary.checkpoint_ids[-1] == b_id
    # The robot kept its goal through the crash, and the restarted server still knows it
    # (persisted beside the checkpoints' ACTIVE record).
    assert [round(float(g), 3) for g in summary.records[-1].goal] == [0.4, 0.1, 0.27]
    assert goal_after.status_code == 200, goal_after.text
    assert [goal_after.json()[k] for k in ("vx", "yaw_rate", "height")] == [0.4, 0.1, 0.27]
    report.add(
        "fault_server_sigkill",
        **audit.as_dict(),
        outage_ticks=restarted_at - killed_at,
        active_after=status["active_checkpoint"]["name"],
        server_goal_after_restart=goal_after.status_code,
    )


def _router(endpoint: str) -> Any:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("router"))
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def test_zenoh_router_restart(server_factory: Any, zenoh_endpoint: str, report: Any) -> None:
    """Server and robot in client mode behind a router that is closed and reopened on its port."""
    router = _router(zenoh_endpoint)
    try:
        live = server_factory(zenoh_mode="client", zenoh_connect=zenoh_endpoint)
        active = live.context.registry.active.checkpoint_id
        conf = ZenohConfig(mode="client", connect=(zenoh_endpoint,))
        robot = InstrumentedRobot(conf).start()
        try:
            robot.wait_policy_ticks(50)
            down_at = len(robot.records)
            router.close()
            time.sleep(1.5)
            router = _router(zenoh_endpoint)
            up_at = len(robot.records)
            robot.wait_policy_ticks(100, after=up_at)
            recovered_at = next(
                i for i, r in enumerate(robot.records[up_at:], up_at) if r.mode == "policy"
            )
        finally:
            summary = robot.stop()
    finally:
        router.close()
    audit = robot.audit()
    _assert_sound(audit)
    assert {r.mode for r in summary.records[down_at:up_at]} >= {"safe"}
    assert live.context.registry.active.checkpoint_id == active
    assert summary.checkpoint_ids == [active]
    report.add(
        "fault_router_restart",
        **audit.as_dict(),
        router_down_ticks=up_at - down_at,
        ticks_to_recover_after_router_up=recovered_at - up_at,
    )


@pytest.fixture
def slow_switch(server_factory: Any, zenoh_endpoint: str) -> Iterator[tuple[Any, dict[str, float]]]:
    """A server whose active engine sleeps `delay["s"]` per batch (a test-only wrapper on the
    engine object; no hook in the product)."""
    live = server_factory()
    engine = live.context.registry.active.engine
    real_infer = engine.infer
    delay = {"s": 0.0}

    def slow_infer(*args: Any, **kwargs: Any) -> Any:
        if delay["s"]:
            time.sleep(delay["s"])
        return real_infer(*args, **kwargs)

    engine.infer = slow_infer  # instance attribute: shadows the method for this engine only
    yield live, delay
    engine.infer = real_infer


def test_slow_server_beyond_the_deadline(
    slow_switch: tuple[Any, dict[str, float]], zenoh_endpoint: str, report: Any
) -> None:
    """For 1.5 s every batch takes 30 ms (1.5 periods), then 150 ms (7.5 periods): the robot
    rides on later plan rows, then goes SAFE; late plans are never applied to the wrong tick."""
    live, delay = slow_switch
    robot = InstrumentedRobot(ZenohConfig(mode="peer", connect=(zenoh_endpoint,))).start()
    phases: dict[str, tuple[int, int]] = {}
    try:
        robot.wait_policy_ticks(50)
        for name, seconds in (("slow_30ms", 0.03), ("slow_150ms", 0.15)):
            start = len(robot.records)
            delay["s"] = seconds
            time.sleep(1.5)
            delay["s"] = 0.0
            phases[name] = (start, len(robot.records))
        after = len(robot.records)
        robot.wait_policy_ticks(50, after=after)
    finally:
        delay["s"] = 0.0
        summary = robot.stop()
    audit = robot.audit()
    _assert_sound(audit)
    modes = {
        name: dict(sorted(_count(r.mode for r in summary.records[a:b]).items()))
        for name, (a, b) in phases.items()
    }
    assert modes["slow_30ms"].get("plan_buffer", 0) > 0, modes
    assert modes["slow_150ms"].get("safe", 0) > 0, modes
    assert audit.errors.get("deadline_expired", 0) > 0  # the server refuses work already late
    assert all(t.is_alive() for t in live.context.service._workers)
    report.add("fault_slow_server", **audit.as_dict(), modes_per_phase=modes)


def _count(items: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for item in items:
        out[item] = out.get(item, 0) + 1
    return out


def test_checkpoint_swaps_during_a_burst(
    server_factory: Any, zenoh_endpoint: str, report: Any
) -> None:
    """8 robots stream at 50 Hz (in their own process) while b, a, b are activated over HTTP:
    every request gets exactly one answer, no error but DEADLINE_EXPIRED (activation competes
    for the same 2 cores), and replies switch checkpoints only at swaps."""
    live = server_factory()
    ids = {p.name: p.checkpoint_id for p in live.context.registry.list()}
    robots = ",".join(f"burst-{i}" for i in range(8))
    streams = StreamProcess(zenoh_endpoint, robots, rate_hz=50.0).start()
    swaps: list[str] = []
    with httpx.Client(base_url=live.http_url, timeout=60) as http:
        time.sleep(1.0)
        for name in ("b.onnx", "a.onnx", "b.onnx"):
            response = http.post(f"/checkpoints/{name}/activate", headers=auth())
            assert response.status_code == 200, response.text
            swaps.append(name)
            time.sleep(1.0)
        status = http.get("/status").json()
    stats = streams.stop()
    total = {
        k: sum(s[k] for s in stats)
        for k in ("sent", "ok", "no_answer", "misses", "duplicates", "mismatched")
    }
    errors = _count(code for s in stats for code, n in s["errors"].items() for _ in range(n))
    assert total["no_answer"] == 0 and total["duplicates"] == 0 and total["mismatched"] == 0, total
    assert set(errors) <= {"deadline_expired"}, errors
    expected = [ids["a.onnx"]] + [ids[n] for n in swaps]
    for s in stats:  # each stream saw the swaps in order (a gap is fine: a swap between its ticks)
        seen = s["checkpoint_ids"]
        it = iter(expected)
        assert all(any(c == e for e in it) for c in seen), (seen, expected)
    assert status["active_checkpoint"]["name"] == "b.onnx"
    report.add("fault_checkpoint_swap", **total, errors=errors, swaps=len(swaps))
