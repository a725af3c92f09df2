"""Auth: every mutating route (enumerated from the app, so a new one cannot slip through) refuses a
missing (401) or wrong (403) token; the comparison is `hmac.compare_digest`; no read endpoint and
no log line carries the token; and zenoh's own access control, with the deployment's ACL file,
lets only the server answer inference and publish goals, with the real server and robot on it."""

from __future__ import annotations

import ast
import inspect
import json
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
import zenoh

from protocol import KeySpace
from tests.support.servers import TOKEN, auth

REPO = Path(__file__).resolve().parents[2]
KEYS = KeySpace()
READ_METHODS = {"GET", "HEAD", "OPTIONS"}
VALID_PARAMS = {"robot_id": "go1", "name": "b.onnx"}
GOAL = {"vx": 0.3, "yaw_rate": 0.0, "height": 0.27}
WRONG_TOKENS = [
    "wrong-token-1234567890",
    TOKEN.upper(),
    TOKEN[:-1],
    TOKEN + "x",
    TOKEN[::-1],
]


def _served_routes(routes: list[Any], prefix: str = "") -> set[tuple[str, str]]:
    """(method, path) of every route FastAPI serves, hidden ones included (it nests included
    routers as `_IncludedRouter`s in recent versions, plain routes in older ones)."""
    found: set[tuple[str, str]] = set()
    for route in routes:
        nested = getattr(route, "original_router", None)
        if nested is not None:
            extra = getattr(getattr(route, "include_context", None), "prefix", "") or ""
            found |= _served_routes(nested.routes, prefix + extra)
        elif getattr(route, "methods", None):
            found |= {(m, prefix + route.path) for m in route.methods}
    return found


def mutating_routes(live: Any) -> list[tuple[str, str]]:
    """(method, path) of every route that may change state: from the schema AND the app itself."""
    schema = httpx.get(f"{live.http_url}/openapi.json", timeout=10).json()
    from_schema = {
        (m.upper(), p)
        for p, ops in schema["paths"].items()
        for m in ops
        if m.upper() not in READ_METHODS
    }
    from server.api import create_app

    from_app = {
        (m, path)
        for m, path in _served_routes(create_app(live.context).routes)
        if m not in READ_METHODS
    }
    assert from_app == from_schema, f"routes missing from the schema: {from_app - from_schema}"
    return sorted(from_schema)


def _request(client: httpx.Client, method: str, path: str, headers: dict[str, str]) -> int:
    url = path.format(**VALID_PARAMS)
    if path == "/checkpoints" and method == "POST":
        files = {"file": ("new.onnx", b"not really onnx")}
        return client.request(method, url, files=files, headers=headers).status_code
    body = GOAL if "goal" in path else None
    return client.request(method, url, json=body, headers=headers).status_code


def test_every_mutating_route_refuses_missing_and_wrong_tokens(
    server_factory: Any, report: Any
) -> None:
    live = server_factory()
    routes = mutating_routes(live)
    assert ("PUT", "/robots/{robot_id}/goal") in routes and ("POST", "/checkpoints") in routes
    missing_headers = [{}, {"Authorization": "Bearer"}, {"Authorization": f"Basic {TOKEN}"},
                       {"Authorization": TOKEN}, {"X-Api-Token": TOKEN}]  # fmt: skip
    tried = 0
    with httpx.Client(base_url=live.http_url, timeout=30) as client:
        for method, path in routes:
            for headers in missing_headers:
                assert _request(client, method, path, headers) == 401, (method, path, headers)
                tried += 1
            for token in WRONG_TOKENS:
                assert _request(client, method, path, auth(token)) == 403, (method, path, token)
                tried += 1
        # Nothing changed: no goal, same checkpoint, no new file.
        assert client.get("/robots/go1/goal").status_code == 404
        assert live.context.registry.active.name == "a.onnx"
        assert not (live.context.registry.directory / "new.onnx").exists()
        # And the right token does get through.
        assert client.put("/robots/go1/goal", json=GOAL, headers=auth()).status_code == 200
        assert client.post("/checkpoints/b.onnx/activate", headers=auth()).status_code == 200
    report.add("auth", mutating_routes=len(routes), refused_requests=tried)


def test_token_comparison_is_constant_time() -> None:
    """Code-level: `bearer_problem` (behind `require_token` and the upload guard) compares with
    hmac.compare_digest, and nothing in server/ compares a secret with == or !=."""
    from server.api import deps

    tree = ast.parse(inspect.getsource(deps.bearer_problem))
    calls = [ast.unparse(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)]
    assert "hmac.compare_digest" in calls
    for path in sorted((REPO / "server").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Compare) and any(
                isinstance(op, ast.Eq | ast.NotEq) for op in node.ops
            ):
                text = ast.unparse(node)
                assert (
                    "secret" not in text and "credentials" not in text and "token ==" not in text
                ), f"{path.name}: {text}"


def _read_everything(client: httpx.Client) -> dict[str, str]:
    schema = client.get("/openapi.json").json()
    paths = [p.format(**VALID_PARAMS) for p, ops in schema["paths"].items() if "get" in ops]
    bodies: dict[str, str] = {"/openapi.json": json.dumps(schema)}
    for path in [*paths, "/", "/docs", "/static/app.js", "/static/index.html"]:
        if path == "/events":
            continue
        response = client.get(path)
        bodies[path] = response.text + json.dumps(dict(response.headers))
    with client.stream("GET", "/events") as response:  # the first frames (hello) are enough
        chunks, deadline = [], time.monotonic() + 1.0
        for chunk in response.iter_text():
            chunks.append(chunk)
            if time.monotonic() > deadline or sum(map(len, chunks)) > 2000:
                break
        bodies["/events"] = "".join(chunks)
    return bodies


def test_read_endpoints_and_error_bodies_expose_no_token(server_factory: Any) -> None:
    live = server_factory()
    with httpx.Client(base_url=live.http_url, timeout=30) as client:
        assert client.put("/robots/go1/goal", json=GOAL, headers=auth()).status_code == 200
        refusals = [
            client.put("/robots/go1/goal", json=GOAL, headers=auth(t)).text for t in WRONG_TOKENS
        ]
        bodies = _read_everything(client)
    assert "/status" in bodies and "/metrics" in bodies and bodies["/events"].startswith("event:")
    for path, body in bodies.items():
        assert TOKEN not in body, f"the token appears in GET {path}"
        assert TOKEN.upper() not in body
    for body in refusals:  # a refusal must not echo what was sent either
        assert not any(t.strip() in body for t in WRONG_TOKENS), body


def test_tokens_never_appear_in_logs(server_process: Any) -> None:
    """`diffuseloco serve` at DEBUG: auth failures, a successful PUT, an upload and an activation."""
    proc = server_process().start()
    with httpx.Client(base_url=proc.url, timeout=30) as client:
        for token in WRONG_TOKENS:
            assert client.put("/robots/go1/goal", json=GOAL, headers=auth(token)).status_code == 403
        assert client.put("/robots/go1/goal", json=GOAL).status_code == 401
        assert client.put("/robots/go1/goal", json=GOAL, headers=auth()).status_code == 200
        files = {"file": ("junk.onnx", b"not onnx")}
        assert client.post("/checkpoints", files=files, headers=auth()).status_code == 201
        assert client.post("/checkpoints/junk.onnx/activate", headers=auth()).status_code == 422
        assert client.post("/checkpoints/b.onnx/activate", headers=auth()).status_code == 200
    proc.stop()
    log = proc.log()
    assert "active checkpoint is now b.onnx" in log, log[-2000:]  # the log did capture the run
    for secret in [TOKEN, *WRONG_TOKENS]:
        assert secret.strip() not in log, f"{secret!r} appears in the server log"


# --- zenoh access control ------------------------------------------------------------------------


def test_acl_only_the_server_answers_and_sets_goals_with_the_real_parts(
    tmp_path: Path, ckpt_dir: Path, zenoh_endpoint: str, report: Any
) -> None:
    """zenoh's access control, generated by deploy/zenoh/make_acl.py, with the real server (user
    `server`, which also hosts the control surface that publishes goals) and a real robot (user
    `go1`); the `observer` user may neither answer inference nor publish goals, and another
    robot's user (`go2`) may not speak for go1."""
    from protocol.messages import Telemetry
    from protocol.session import ZenohConfig
    from robot_client.config import RobotClientConfig
    from robot_client.loop import RobotClient
    from server.runner import start_server
    from tests.support.servers import server_settings
    from tests.support.zenoh_acl import load_make_acl

    generated = tmp_path / "generated"
    load_make_acl().generate(generated, ["go1", "go2"], connect=zenoh_endpoint)
    config = zenoh.Config.from_file(str(generated / "router-acl.json5"))
    config.insert_json5("listen/endpoints", json.dumps([zenoh_endpoint]))

    def client_conf(user: str) -> ZenohConfig:
        path = generated / f"client-{user}.json5"
        return ZenohConfig(mode="client", connect=(zenoh_endpoint,), config_file=str(path))

    settings = server_settings(
        ckpt_dir,
        zenoh_endpoint,
        server_id="srv-rel",
        zenoh_mode="client",
        zenoh_connect=zenoh_endpoint,
        zenoh_config=client_conf("server").config_file,
    )
    forged: list[str] = []
    watched: list[bytes] = []
    with zenoh.open(config), start_server(settings) as live:
        with (
            zenoh.open(client_conf("observer").to_zenoh()) as rogue,
            zenoh.open(client_conf("go2").to_zenoh()) as other_robot,
        ):
            declared = [
                rogue.declare_queryable(
                    KEYS.infer_all(), lambda q: forged.append(str(q.key_expr)), complete=True
                ),
                rogue.declare_subscriber(
                    KEYS.telemetry_all(), lambda s: watched.append(s.payload.to_bytes())
                ),
            ]
            robot = RobotClientConfig(
                robot_id="go1", zenoh=client_conf("go1"), lockstep=True,
                startup_wait=10.0, reply_timeout=2.0,
            )  # fmt: skip
            with RobotClient(robot) as client:
                deadline = time.monotonic() + 10
                while client.transport.goals.get() is None and time.monotonic() < deadline:
                    rogue.put(KEYS.goal("go1"), b"forged goal")  # denied by the router
                    other_robot.put(KEYS.goal("go1"), b"forged goal")
                    httpx.put(f"{live.http_url}/robots/go1/goal", json=GOAL, headers=auth())
                    time.sleep(0.2)
                for _ in range(5):
                    rogue.put(KEYS.goal("go1"), b"forged goal")
                    other_robot.put(KEYS.telemetry("go1"), b"forged telemetry")
                summary = client.run(ticks=30)
                goal = client.transport.goals.get()
                rejected = client.transport.goals.rejected
            for entity in declared:
                entity.undeclare()
        active = live.context.registry.active.checkpoint_id
        telemetry_seen = live.context.metrics.telemetry._value.get()
    assert goal is not None and goal.vx == pytest.approx(0.3), "the server's goal never arrived"
    assert rejected == 0, "a forged goal reached the robot"
    assert not forged, f"a user without the server role got inference queries: {forged[:3]}"
    policy = sum(r.mode == "policy" for r in summary.records)
    assert policy >= 25, json.dumps(summary.as_dict())
    assert summary.checkpoint_ids == [active]
    assert telemetry_seen > 0, "the server never received the robot's telemetry"
    from protocol.codec import decode

    assert watched, "the observer role may watch telemetry"
    assert all(decode(w, Telemetry).robot_id == "go1" for w in watched), "go2's forgery arrived"
    report.add("zenoh_acl_generated", robot_policy_ticks=policy, forged_queries=len(forged))
