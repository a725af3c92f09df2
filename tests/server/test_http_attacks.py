"""Attacks on the control surface (issue 18), against a real uvicorn + Zenoh server on loopback.

Raw sockets where the attack is about bytes on the wire (a chunked upload that never ends,
headers sent one byte at a time); httpx elsewhere.
"""

from __future__ import annotations

import select
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

from protocol.messages import Telemetry
from server.api.security import host_name
from server.fleet import Fleet
from server.runner import RunningServer
from tests.support.servers import auth, declare_robot, publish_telemetry
from tests.support.waiting import wait_until


def _connect(server: RunningServer) -> socket.socket:
    sock = socket.create_connection((server.host, server.port), timeout=10)
    sock.settimeout(10)
    return sock


def _status_of(sock: socket.socket) -> int:
    head = b""
    while b"\r\n" not in head:
        chunk = sock.recv(4096)
        if not chunk:
            break
        head += chunk
    return int(head.split(b" ", 2)[1]) if head.startswith(b"HTTP/1.1") else 0


def _upload_head(server: RunningServer, headers: dict[str, str]) -> bytes:
    lines = [
        "POST /checkpoints HTTP/1.1",
        f"Host: 127.0.0.1:{server.port}",
        "Content-Type: multipart/form-data; boundary=XX",
        "Transfer-Encoding: chunked",
        *(f"{k}: {v}" for k, v in headers.items()),
    ]
    return ("\r\n".join(lines) + "\r\n\r\n").encode()


def _temp_files(ckpt_dir: Path) -> list[Path]:
    return [p for p in ckpt_dir.iterdir() if p.name.endswith(".part")]


def test_upload_without_token_is_refused_before_any_body_byte(
    server: RunningServer, ckpt_dir: Path
) -> None:
    # The attack: a chunked upload with no token. The answer must come after the headers alone,
    # while not one body byte has been sent, so nothing can be spooled.
    for headers, want in (({}, 401), ({"Authorization": "Bearer wrong-token-123"}, 403)):
        with _connect(server) as sock:
            sock.sendall(_upload_head(server, headers))
            assert _status_of(sock) == want
    assert not _temp_files(ckpt_dir)


def test_chunked_upload_is_cut_off_at_the_limit(
    server_factory: Callable[..., RunningServer], ckpt_dir: Path
) -> None:
    # 1 MB limit (+1 MB for the multipart framing): a chunked body that never ends is answered
    # 413 once it passes the limit, while the sender is still sending.
    server = server_factory(max_upload_mb=1.0)
    chunk = b"x" * 65536
    frame = f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n"
    with _connect(server) as sock:
        sock.sendall(_upload_head(server, auth()))
        part = (
            b"--XX\r\nContent-Disposition: form-data; name=file; filename=big.onnx\r\n"
            b"Content-Type: application/octet-stream\r\n\r\n"
        )
        sock.sendall(b"%x\r\n%s\r\n" % (len(part), part))
        sent, status = 0, 0
        while sent < 64 * 1024 * 1024 and not status:  # never more than 64 MB, whatever happens
            if select.select([sock], [], [], 0)[0]:  # the server answered: read it
                status = _status_of(sock)
                break
            try:
                sock.sendall(frame)
            except (BrokenPipeError, ConnectionResetError):
                status = _status_of(sock)
                break
            sent += len(chunk)
        assert sent < 16 * 1024 * 1024, "the server kept reading past its limit"
        assert status == 413
    assert not _temp_files(ckpt_dir)


def test_host_header_must_name_this_server(server: RunningServer) -> None:
    # DNS rebinding: a page on evil.example resolves its own name to 127.0.0.1 and reads /status.
    with httpx.Client(base_url=server.http_url, timeout=10.0) as http:
        assert http.get("/status").status_code == 200
        for host in ("evil.example", "evil.example:8000", "127.0.0.1.evil.example"):
            resp = http.get("/status", headers={"Host": host})
            assert resp.status_code == 400, host
        assert http.get("/status", headers={"Host": "localhost"}).status_code == 200


def test_allowed_hosts_extend_the_host_check(server_factory: Callable[..., RunningServer]) -> None:
    server = server_factory(allowed_hosts="robots.lab, 10.0.0.5")
    with httpx.Client(base_url=server.http_url, timeout=10.0) as http:
        assert http.get("/health", headers={"Host": "robots.lab:8000"}).status_code == 200
        assert http.get("/health", headers={"Host": "10.0.0.5"}).status_code == 200
        assert http.get("/health", headers={"Host": "other.lab"}).status_code == 400


def test_host_name_parsing() -> None:
    assert host_name("[::1]:8000") == "::1"
    assert host_name("Example.COM:80") == "example.com"
    assert host_name("::1") == "::1"
    assert host_name("") == ""


def test_every_response_has_csp_and_frame_headers(server: RunningServer) -> None:
    with httpx.Client(base_url=server.http_url, timeout=10.0) as http:
        for path in ("/", "/status", "/static/app.js", "/nope", "/docs"):
            headers = http.get(path).headers
            csp = headers["content-security-policy"]
            assert "frame-ancestors 'none'" in csp and "script-src 'self'" in csp, path
            assert "unsafe-inline" not in csp.split("script-src")[1].split(";")[0]
            assert headers["x-frame-options"] == "DENY"
            assert headers["x-content-type-options"] == "nosniff"


def test_slow_headers_are_cut_off(server_factory: Callable[..., RunningServer]) -> None:
    # Slowloris: a request line and then one header byte every 0.2 s, for ever.
    server = server_factory(header_timeout_s=1.0)
    with _connect(server) as sock:
        sock.sendall(b"GET /status HTTP/1.1\r\n")
        closed = False
        for byte in (b"X-Slow: " + b"a" * 200)[:200]:
            try:
                sock.sendall(bytes([byte]))
                sock.settimeout(0.2)
                if sock.recv(1) == b"":
                    closed = True
                    break
            except TimeoutError:
                continue
            except (BrokenPipeError, ConnectionResetError):
                closed = True
                break
        assert closed, "the server kept a connection open whose headers never ended"
    # A normal client is unaffected.
    with httpx.Client(base_url=server.http_url, timeout=10.0) as http:
        assert http.get("/health").status_code == 200


def test_event_streams_are_capped(server_factory: Callable[..., RunningServer]) -> None:
    server = server_factory(max_event_streams=2)
    with httpx.Client(base_url=server.http_url, timeout=10.0) as http:
        with http.stream("GET", "/events") as first, http.stream("GET", "/events") as second:
            assert first.status_code == second.status_code == 200
            refused = http.get("/events")
            assert refused.status_code == 503 and refused.headers["retry-after"]
        # Closed streams give their slots back.
        wait_until(lambda: server.context.fleet.events.count() == 0)
        with http.stream("GET", "/events") as again:
            assert again.status_code == 200


def test_streams_dropped_at_once_give_their_slots_back(
    server_factory: Callable[..., RunningServer],
) -> None:
    # Clients that ask for /events and hang up at once, over and over, must not use up the cap.
    server = server_factory(max_event_streams=4)
    for _ in range(40):
        with _connect(server) as sock:
            sock.sendall(f"GET /events HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n\r\n".encode())
    # A count of 0 can come before the server has read every dropped request (one read late
    # takes a slot until its disconnect is seen), so the check is that a new stream gets a slot
    # within the wait, which fails only if dropped streams keep theirs.
    with httpx.Client(base_url=server.http_url, timeout=10.0) as http:

        def a_slot_is_free() -> bool:
            with http.stream("GET", "/events") as again:
                return again.status_code == 200

        wait_until(a_slot_is_free, timeout=10.0, period=0.2)
    wait_until(lambda: server.context.fleet.events.count() == 0)


def test_event_stream_delivers_without_polling(server: RunningServer) -> None:
    got: list[str] = []

    def read() -> None:
        with (
            httpx.Client(base_url=server.http_url, timeout=10.0) as http,
            http.stream("GET", "/events") as resp,
        ):
            for line in resp.iter_lines():
                got.append(line)
                if line == "event: goal":
                    return

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    wait_until(lambda: server.context.fleet.events.count() == 1)
    with httpx.Client(base_url=server.http_url, timeout=10.0) as http:
        resp = http.put(
            "/robots/go1/goal", json={"vx": 0.1, "yaw_rate": 0.0, "height": 0.27}, headers=auth()
        )
        assert resp.status_code == 200
    thread.join(10)
    assert "event: goal" in got


def test_fake_robot_ids_cannot_fill_the_table(server: RunningServer, robot_session: Any) -> None:
    # The attack: telemetry under 1,100 invented ids. None of them holds a liveliness token, so
    # none gets an entry; a real robot that joins afterwards appears.
    for i in range(1100):
        publish_telemetry(robot_session, f"fake-{i}")
    _present = declare_robot(robot_session, "real-1")
    wait_until(
        lambda: (
            publish_telemetry(robot_session, "real-1")
            or any(r["robot_id"] == "real-1" for r in server.context.fleet.robots())
        )
    )
    ids = {r["robot_id"] for r in server.context.fleet.robots()}
    assert ids == {"real-1"}
    _present.undeclare()
    wait_until(lambda: not server.context.fleet.robots())


def _telemetry(robot_id: str) -> Telemetry:
    import numpy as np

    return Telemetry(
        robot_id=robot_id,
        tick=1,
        time=time.time(),
        base_lin_vel=np.zeros(3, np.float32),
        base_ang_vel=np.zeros(3, np.float32),
        goal=np.zeros(3, np.float32),
        contacts=[True] * 4,
        mode="policy",
        latency_ms=1.0,
        deadline_misses=0,
    )


def test_silent_robots_expire_and_goals_outlive_them() -> None:
    fleet = Fleet(ttl_s=0.2)
    fleet.note_alive("go1", True)
    fleet.note_telemetry(_telemetry("go1"))
    assert [r["robot_id"] for r in fleet.robots()] == ["go1"]
    from protocol import Goal

    fleet.note_goal(Goal("go1", 0.2, 0.0, 0.27, 5, time.time()))
    time.sleep(0.3)
    assert fleet.robots() == []  # not heard from: gone, although its token was never withdrawn
    assert fleet.next_goal_seq("go1") == 6  # the goal it was sent is still remembered
    fleet.note_telemetry(_telemetry("go1"))  # it speaks again: back, with its goal
    assert fleet.robots()[0]["goal"]["seq"] == 5
