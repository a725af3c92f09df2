"""What `make compose-smoke` (a real `docker compose up`, not run in CI) found, kept checked
without a Docker engine: the compose file and Dockerfile work on Debian 12's engine and offline,
the Zenoh router stand-in behaves like zenohd where compose relies on it, and the smoke test's
velocity verdict."""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from protocol.session import ZenohConfig, open_session
from scripts.compose_smoke_watch import Sample, judge
from server.process import free_port

REPO = Path(__file__).resolve().parents[2]
STAND_IN = REPO / "deploy" / "stand-ins" / "zenoh-router"


def test_no_healthcheck_needs_docker_engine_25(compose_raw: dict[str, Any]) -> None:
    """`start_interval` makes Docker Engine < 25 refuse to create the container (seen with
    Debian 12's docker.io 20.10: "can't set healthcheck.start_interval")."""
    for name, service in compose_raw["services"].items():
        assert "start_interval" not in (service.get("healthcheck") or {}), name


def test_dockerfile_builds_offline() -> None:
    text = (REPO / "Dockerfile").read_text()
    # A `# syntax=` directive makes BuildKit pull its frontend from Docker Hub before anything.
    assert not any(line.lower().startswith("# syntax=") for line in text.splitlines())
    assert "COPY wheelhouse/ /wheels/" in text and "PIP_FIND_LINKS=/wheels" in text
    assert "ARG PIP_NO_INDEX=0" in text and "PIP_NO_INDEX=${PIP_NO_INDEX}" in text
    # The folder exists in a clean clone (COPY of a missing path fails), with no wheels in git.
    tracked = subprocess.run(
        ["git", "ls-files", "wheelhouse"], cwd=REPO, capture_output=True, text=True
    ).stdout.split()
    assert tracked == ["wheelhouse/README.md"]


def test_wheel_packages_every_static_file(tmp_path: Path) -> None:
    """The image installs the wheel, so a page file that package-data misses is missing there,
    vendored files in subfolders of static/ included."""
    import tomllib
    from glob import glob

    setuptools = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    patterns = setuptools["package-data"]["server"]

    def packaged(root: Path) -> set[str]:
        found = {p for pattern in patterns for p in glob(pattern, root_dir=root, recursive=True)}
        return {p for p in found if (root / p).is_file()}

    server = REPO / "server"
    files = {str(p.relative_to(server)) for p in (server / "static").rglob("*") if p.is_file()}
    assert files and files <= packaged(server), files - packaged(server)
    nested = tmp_path / "static" / "vendor" / "lib.js"
    nested.parent.mkdir(parents=True)
    nested.write_text("")
    assert packaged(tmp_path) == {"static/vendor/lib.js"}


def test_judge_velocity() -> None:
    walking = [Sample(vx, "id1", False) for vx in (0.45, 0.55, 0.5, 0.52)]
    assert judge(walking, 0.5, 0.1).ok
    assert judge(walking, 0.5, 0.1, expect_checkpoint="id1").ok
    off = judge(walking, 0.2, 0.1)
    assert not off.ok and "not within" in off.reason
    assert not judge(walking, 0.5, 0.1, expect_checkpoint="id2").ok
    assert not judge([*walking, Sample(0.5, "id1", True)], 0.5, 0.1).ok
    # A new goal 0.2 m/s away, both within tolerance: the mean must still move half the way.
    assert judge(walking, 0.4, 0.15, changed_from=0.2).ok
    stuck = judge(walking, 0.7, 0.25, changed_from=0.5)
    assert not stuck.ok and "barely moved" in stuck.reason
    empty = judge([], 0.5, 0.1)
    assert not empty.ok and math.isnan(empty.mean_vx)


@pytest.fixture
def stand_in_router() -> Any:
    """The router stand-in as the image runs it: `zenohd -c router.json5 --listen <loopback>`."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = REPO / "deploy" / "zenoh" / "router.json5"
    proc = subprocess.Popen(
        [sys.executable, str(STAND_IN / "zenohd.py"), "-c", str(config), "--listen", endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        port = int(endpoint.rsplit(":", 1)[1])
        deadline = time.monotonic() + 30
        while True:  # `nc -z`, as compose's healthcheck does
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError as exc:
                if proc.poll() is not None or time.monotonic() > deadline:
                    output = proc.stdout.read() if proc.poll() is not None else ""
                    raise AssertionError(f"the stand-in router never listened: {output}") from exc
                time.sleep(0.1)
        yield proc, endpoint
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)


def test_router_stand_in_routes_and_stops_on_sigterm(stand_in_router: Any) -> None:
    proc, endpoint = stand_in_router
    client = ZenohConfig(mode="client", connect=(endpoint,))
    received: list[bytes] = []
    with open_session(client) as sub_session, open_session(client) as pub_session:
        sub = sub_session.declare_subscriber("smoke/ping", lambda s: received.append(s.payload))
        deadline = time.monotonic() + 20
        while not received and time.monotonic() < deadline:
            pub_session.put("smoke/ping", b"1")  # through the router: clients never meet
            time.sleep(0.1)
        sub.undeclare()
    assert received, "no sample crossed the stand-in router"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=15) == 0  # docker stop must not need SIGKILL
    assert "stopping" in proc.stdout.read()


def test_router_stand_in_rejects_unknown_options() -> None:
    run = subprocess.run(
        [sys.executable, str(STAND_IN / "zenohd.py"), "--rest-http-port", "8000"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert run.returncode == 2 and "unrecognized arguments" in run.stderr
