"""The HTTP control surface against a real uvicorn + Zenoh server on loopback."""

from __future__ import annotations

import json
import queue
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import pytest

from protocol import ErrorReply, Goal, InferenceReply, KeySpace, decode
from robot_client.request_stream import make_request, wait_for_server
from server.runner import RunningServer
from tests.support.onnx_models import HISTORY, build_checkpoint
from tests.support.queries import ask
from tests.support.servers import TOKEN, auth, declare_robot, publish_telemetry
from tests.support.waiting import wait_until

KEYS = KeySpace()
GOAL = {"vx": 0.4, "yaw_rate": -0.2, "height": 0.27}


def client(server: RunningServer) -> httpx.Client:
    return httpx.Client(base_url=server.http_url, timeout=10.0)


def goal_listener(session: Any, robot_id: str) -> tuple[Any, queue.Queue[Goal]]:
    received: queue.Queue[Goal] = queue.Queue()
    sub = session.declare_subscriber(
        KEYS.goal(robot_id), lambda s: received.put(decode(s.payload.to_bytes(), Goal))
    )
    return sub, received


def test_health_ready_status(server: RunningServer) -> None:
    with client(server) as http:
        assert http.get("/health").json() == {"status": "ok"}
        assert http.get("/ready").json() == {"ready": True, "reasons": []}
        status = http.get("/status").json()
    assert status["server_id"] == "srv-test"
    assert status["active_checkpoint"]["name"] == "a.onnx"
    assert status["active_checkpoint"]["metadata"]["history"] == 4
    assert TOKEN not in json.dumps(status)


def test_not_ready_without_model(
    server_factory: Callable[..., RunningServer], tmp_path: Path
) -> None:
    server = server_factory(ckpt_dir=tmp_path / "none", checkpoint=None)
    with client(server) as http:
        resp = http.get("/ready")
        assert resp.status_code == 503 and "no active checkpoint" in resp.json()["reasons"]
        assert http.put("/robots/r1/goal", json=GOAL, headers=auth()).status_code == 409


def test_goal_round_trip(server: RunningServer, robot_session: Any) -> None:
    sub, received = goal_listener(robot_session, "go1")
    _present = declare_robot(robot_session, "go1")
    with client(server) as http:
        assert http.get("/robots/go1/goal").status_code == 404
        time.sleep(0.3)  # let the subscriber's interest reach the server
        resp = http.put("/robots/go1/goal", json=GOAL, headers=auth())
        assert resp.status_code == 200, resp.text
        body = resp.json()
        goal = received.get(timeout=5)
        assert (goal.robot_id, goal.vx, goal.yaw_rate, goal.height) == ("go1", 0.4, -0.2, 0.27)
        assert goal.seq == body["seq"] == 1
        got = http.get("/robots/go1/goal").json()
        assert {k: got[k] for k in GOAL} == GOAL
        assert http.put("/robots/go1/goal", json=GOAL, headers=auth()).json()["seq"] == 2
        assert any(r["robot_id"] == "go1" for r in http.get("/robots").json())
    sub.undeclare()


@pytest.mark.parametrize(
    "body",
    [
        {"vx": 5.0, "yaw_rate": 0.0, "height": 0.27},
        {"vx": 0.1, "yaw_rate": -1.5, "height": 0.27},
        {"vx": 0.1, "yaw_rate": 0.0, "height": 0.05},
        {"vx": 0.1, "yaw_rate": 0.0},
        {"vx": "fast", "yaw_rate": 0.0, "height": 0.27},
        {"vx": 0.1, "yaw_rate": 0.0, "height": 0.27, "extra": 1},
    ],
)
def test_bad_goal_is_422_and_not_published(
    server: RunningServer, robot_session: Any, body: dict
) -> None:
    sub, received = goal_listener(robot_session, "go1")
    with client(server) as http:
        time.sleep(0.2)
        assert http.put("/robots/go1/goal", json=body, headers=auth()).status_code == 422
        assert http.put("/robots/bad$id/goal", json=GOAL, headers=auth()).status_code == 422
        assert http.get("/robots/go1/goal").status_code == 404
    time.sleep(0.3)
    assert received.empty()
    sub.undeclare()


MUTATIONS: list[tuple[str, str, dict[str, Any]]] = [
    ("PUT", "/robots/go1/goal", {"json": GOAL}),
    ("POST", "/checkpoints", {"files": {"file": ("c.onnx", b"x")}}),
    ("POST", "/checkpoints/b.onnx/activate", {}),
]


@pytest.mark.parametrize(("method", "path", "kwargs"), MUTATIONS)
def test_mutations_need_the_token(
    server: RunningServer, method: str, path: str, kwargs: dict
) -> None:
    with client(server) as http:
        assert http.request(method, path, **kwargs).status_code == 401
        assert (
            http.request(method, path, headers={"Authorization": "Basic abc"}, **kwargs).status_code
            == 401
        )
        assert (
            http.request(method, path, headers=auth("wrong-token-123"), **kwargs).status_code == 403
        )
        assert http.get("/status").json()["active_checkpoint"]["name"] == "a.onnx"
        assert http.get("/robots/go1/goal").status_code == 404
        assert "c.onnx" not in {c["name"] for c in http.get("/checkpoints").json()}


def test_insecure_local_needs_no_token(server_factory: Callable[..., RunningServer]) -> None:
    server = server_factory(api_token=None, insecure_local=True)
    with client(server) as http:
        assert http.put("/robots/go1/goal", json=GOAL).status_code == 200


def test_upload_limits_and_names(
    server_factory: Callable[..., RunningServer], ckpt_dir: Path
) -> None:
    server = server_factory(max_upload_mb=0.01)  # ~10 KB
    data = (ckpt_dir / "b.onnx").read_bytes()
    before = sorted(p.name for p in ckpt_dir.iterdir())
    with client(server) as http:
        resp = http.post(
            "/checkpoints", files={"file": ("big.onnx", b"x" * 20_000)}, headers=auth()
        )
        assert resp.status_code == 413
        for name in ("../evil.onnx", "sub/evil.onnx", "evil.txt", ".evil.onnx"):
            resp = http.post(
                "/checkpoints",
                files={"file": ("f.onnx", data)},
                data={"name": name},
                headers=auth(),
            )
            assert resp.status_code == 400, name
        assert sorted(p.name for p in ckpt_dir.iterdir()) == before
        assert not (ckpt_dir.parent / "evil.onnx").exists()
        resp = http.post("/checkpoints", files={"file": ("c.onnx", data)}, headers=auth())
        assert resp.status_code == 201 and resp.json()["name"] == "c.onnx"
        assert (
            http.post("/checkpoints", files={"file": ("c.onnx", data)}, headers=auth()).status_code
            == 409
        )
    assert (ckpt_dir / "c.onnx").read_bytes() == data
    assert not [p for p in ckpt_dir.iterdir() if p.name.endswith(".part")]


def test_corrupt_checkpoint_rejected_old_keeps_serving(
    server: RunningServer, robot_session: Any, ckpt_dir: Path
) -> None:
    wait_for_server(robot_session, KEYS, history=HISTORY)
    old_id = server.context.registry.active.checkpoint_id
    corrupt = (ckpt_dir / "b.onnx").read_bytes()[:-40]
    mismatched = build_checkpoint(
        ckpt_dir.parent / "m.onnx", history=4, graph_history=8
    ).read_bytes()
    with client(server) as http:
        for name, data in (("corrupt.onnx", corrupt), ("mismatch.onnx", mismatched)):
            assert (
                http.post("/checkpoints", files={"file": (name, data)}, headers=auth()).status_code
                == 201
            )
            resp = http.post(f"/checkpoints/{name}/activate", headers=auth())
            assert resp.status_code == 422 and resp.json()["detail"]
            assert http.get("/status").json()["active_checkpoint"]["checkpoint_id"] == old_id
        assert http.post("/checkpoints/nope.onnx/activate", headers=auth()).status_code == 404
    reply = ask(robot_session, KEYS, make_request("r1", history=HISTORY))[0]
    assert isinstance(reply, InferenceReply) and reply.checkpoint_id == old_id


def test_swap_under_load_loses_nothing(
    server: RunningServer, robot_session: Any, ckpt_dir: Path
) -> None:
    wait_for_server(robot_session, KEYS, history=HISTORY)
    registry = server.context.registry
    valid_ids = {i.checkpoint_id for i in registry.list()}
    replies: list[Any] = []
    stop = threading.Event()

    def robot() -> None:
        seq = 0
        while not stop.is_set():
            seq += 1
            replies.append(ask(robot_session, KEYS, make_request("r1", seq=seq, history=HISTORY)))

    thread = threading.Thread(target=robot)
    thread.start()
    try:
        with client(server) as http:
            for name in ("b.onnx", "a.onnx", "b.onnx", "a.onnx"):
                time.sleep(0.15)
                assert http.post(f"/checkpoints/{name}/activate", headers=auth()).status_code == 200
            time.sleep(0.15)
    finally:
        stop.set()
        thread.join()
    assert len(replies) > 20
    assert all(len(r) == 1 for r in replies), "every request answered exactly once"
    flat = [r[0] for r in replies]
    assert not [r for r in flat if isinstance(r, ErrorReply)]
    seen = {r.checkpoint_id for r in flat}
    assert seen <= valid_ids and len(seen) == 2


def test_active_checkpoint_survives_restart(
    server_factory: Callable[..., RunningServer], ckpt_dir: Path
) -> None:
    first = server_factory()
    with client(first) as http:
        assert http.post("/checkpoints/b.onnx/activate", headers=auth()).status_code == 200
    b_id = first.context.registry.active.checkpoint_id
    second = server_factory(
        zenoh_listen="", server_id="srv-second"
    )  # same dir, same --checkpoint a.onnx
    with client(second) as http:
        active = http.get("/status").json()["active_checkpoint"]
    assert (active["name"], active["checkpoint_id"]) == ("b.onnx", b_id)


def test_metrics_count_requests_errors_batches(server: RunningServer, robot_session: Any) -> None:
    wait_for_server(robot_session, KEYS, history=HISTORY)
    ask(robot_session, KEYS, make_request("r1", history=6))
    with client(server) as http:
        text = http.get("/metrics").text
    assert "diffuseloco_infer_requests_total" in text
    assert 'diffuseloco_infer_errors_total{code="model_mismatch"} 1.0' in text
    assert "diffuseloco_batch_size_bucket" in text and "diffuseloco_infer_seconds_bucket" in text


def test_events_stream_goals_and_checkpoints(server: RunningServer) -> None:
    events: list[tuple[str, dict]] = []
    with (
        httpx.Client(base_url=server.http_url, timeout=10.0) as http,
        http.stream("GET", "/events") as stream,
    ):

        def mutate() -> None:
            time.sleep(0.3)
            with client(server) as other:
                other.put("/robots/go1/goal", json=GOAL, headers=auth())
                other.post("/checkpoints/b.onnx/activate", headers=auth())

        thread = threading.Thread(target=mutate)
        thread.start()
        kind = None
        for line in stream.iter_lines():
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                events.append((kind or "", json.loads(line[6:])))
                if {"goal", "checkpoint"} <= {k for k, _ in events}:
                    break
        thread.join()
    kinds = [k for k, _ in events]
    assert kinds[0] == "hello" and events[0][1]["checkpoint"]["name"] == "a.onnx"
    assert dict(events)["goal"]["vx"] == 0.4
    assert dict(events)["checkpoint"]["name"] == "b.onnx"


def test_openapi_and_page(server: RunningServer) -> None:
    with client(server) as http:
        paths = http.get("/openapi.json").json()["paths"]
        assert {
            "/robots/{robot_id}/goal",
            "/checkpoints",
            "/checkpoints/{name}/activate",
            "/status",
        } <= set(paths)
        page = http.get("/")
        assert page.status_code == 200 and "diffuseloco" in page.text
        assert http.get("/static/app.js").status_code == 200


def test_docs_page_is_served_from_this_server(server: RunningServer) -> None:
    """/docs needs no CDN: every script and stylesheet it names is served here, and non-empty."""
    with client(server) as http:
        docs = http.get("/docs")
        assert docs.status_code == 200
        refs = re.findall(r'(?:src|href)="([^"]+)"', docs.text)
        assert "/docs-assets/swagger-ui-bundle.js" in refs and "/static/docs.js" in refs
        assert "<script>" not in docs.text, "no inline script: the page must pass script-src 'self'"
        for ref in refs:
            assert ref.startswith("/"), f"{ref} leaves this server"
            asset = http.get(ref)
            assert asset.status_code == 200 and len(asset.content) > 100, ref
        assert "SwaggerUIBundle" in http.get("/docs-assets/swagger-ui-bundle.js").text


def test_telemetry_shows_in_status(server: RunningServer, robot_session: Any) -> None:
    _present = declare_robot(robot_session, "go1")
    time.sleep(0.3)
    wait_until(
        lambda: (
            publish_telemetry(robot_session, "go1", mode="plan_buffer", latency_ms=7.5)
            or _seen(server, "go1")
        )
    )
    robot = next(r for r in server.context.fleet.robots() if r["robot_id"] == "go1")
    assert robot["telemetry"]["mode"] == "plan_buffer" and robot["latency_ms"] == 7.5


def _seen(server: RunningServer, robot_id: str) -> bool:
    return any(r["robot_id"] == robot_id and r["telemetry"] for r in server.context.fleet.robots())


@pytest.mark.parametrize(("err", "status"), [(28, 507), (30, 503)])  # ENOSPC, EROFS
def test_storage_errors_map_to_507_503(
    server: RunningServer, ckpt_dir: Path, monkeypatch: pytest.MonkeyPatch, err: int, status: int
) -> None:
    def fail(*_: object) -> None:
        raise OSError(err, "simulated")

    monkeypatch.setattr("server.checkpoints.os.link", fail)  # how an upload places its file
    before = sorted(p.name for p in ckpt_dir.iterdir())
    with client(server) as http:
        resp = http.post("/checkpoints", files={"file": ("c.onnx", b"data")}, headers=auth())
    assert resp.status_code == status and "simulated" in resp.json()["detail"]
    assert sorted(p.name for p in ckpt_dir.iterdir()) == before


def test_liveliness_token_per_server(server: RunningServer, robot_session: Any) -> None:
    def alive() -> set[str]:
        return {
            str(r.ok.key_expr)
            for r in robot_session.liveliness().get(KEYS.servers_alive(), timeout=1.0)
            if r.ok
        }

    assert wait_until(lambda: KEYS.server_alive("srv-test") in alive())


def test_goals_survive_restart(
    server_factory: Callable[..., RunningServer], ckpt_dir: Path
) -> None:
    first = server_factory()
    with client(first) as http:
        assert http.put("/robots/go1/goal", json=GOAL, headers=auth()).status_code == 200
        assert http.put("/robots/go1/goal", json=GOAL, headers=auth()).json()["seq"] == 2
    second = server_factory(zenoh_listen="", server_id="srv-second")  # same directory
    with client(second) as http:
        got = http.get("/robots/go1/goal").json()
        assert {k: got[k] for k in GOAL} == GOAL and got["seq"] == 2
        assert http.put("/robots/go1/goal", json=GOAL, headers=auth()).json()["seq"] == 3


def test_unreadable_goals_file_is_ignored(tmp_path: Path) -> None:
    from server.fleet import Fleet

    path = tmp_path / "GOALS.json"
    path.write_text("{not json")
    assert Fleet(goals_path=path).goal_of("go1") is None
