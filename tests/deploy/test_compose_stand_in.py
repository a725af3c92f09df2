"""compose.yaml's three roles run as plain processes, since CI has no Docker engine.

In place of the router image: a router-mode Zenoh session in this process, opened from
deploy/zenoh/router.json5 on a free loopback port. The server and the robot run as the `command:`
of their compose services (`diffuseloco <command>`, the image's entrypoint), in environments built
from their compose `environment:` blocks with only what a container sees differently rewritten:
the router endpoint (tcp/router:7447 -> loopback), the checkpoint volume (/checkpoints -> a temporary
directory holding a small random checkpoint named like the compose default), and the HTTP port.
The compose healthchecks of the server and the robot are run too, as written.

Checks: /health goes OK and the server healthcheck passes; the robot's telemetry and inference
traffic reach the server (GET /status lists it); the robot healthcheck finds its liveliness token;
a goal PUT needs the bearer token and, with it, reaches the robot (its telemetry reports the goal).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from protocol.session import ZenohConfig, open_session

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

COMPOSE_ROUTER_ENDPOINT = "tcp/router:7447"
STARTUP_S = 90.0
from robot_client.demo import free_port  # noqa: E402

GOAL = {"vx": 0.5, "yaw_rate": 0.0, "height": 0.27}


def container_env(
    service: dict[str, Any],
    deploy: Any,
    *,
    endpoint: str,
    volumes: dict[str, Path],
    http_port: int | None = None,
) -> dict[str, str]:
    """The service's compose environment, as the process would see it inside its container,
    with the router endpoint, volume paths and HTTP port mapped to this machine."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("DIFFUSELOCO_")}
    service_env = deploy.service_environment(service)
    assert service_env["DIFFUSELOCO_ZENOH_CONNECT"] == COMPOSE_ROUTER_ENDPOINT
    for key, value in service_env.items():
        if value == COMPOSE_ROUTER_ENDPOINT:
            value = endpoint
        elif value in volumes:
            value = str(volumes[value])
        env[key] = value
    if "DIFFUSELOCO_HTTP_HOST" in env:
        assert env["DIFFUSELOCO_HTTP_HOST"] == "0.0.0.0"
        env["DIFFUSELOCO_HTTP_HOST"] = "127.0.0.1"
    if http_port is not None:
        assert env["DIFFUSELOCO_HTTP_PORT"] == "8000"
        env["DIFFUSELOCO_HTTP_PORT"] = str(http_port)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def volume_map(service: dict[str, Any], deploy: Any, host_dirs: dict[str, Path]) -> dict[str, Path]:
    """Container path -> stand-in host path for the service's bind mounts we provide."""
    mapping = {}
    for volume in service.get("volumes", []):
        source, target = str(volume).split(":")[:2]
        if source in host_dirs:
            mapping[target] = host_dirs[source]
    return mapping


class Proc:
    """A `diffuseloco` subprocess with its output in a log file, stopped like `docker stop`."""

    def __init__(self, name: str, command: list[str], env: dict[str, str], workdir: Path) -> None:
        self.name = name
        self.log_path = workdir / f"{name}.log"
        self._log = self.log_path.open("wb")
        self.popen = subprocess.Popen(
            [sys.executable, "-m", "diffuseloco_cli.main", *command],
            env=env,
            cwd=workdir,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def log_tail(self, chars: int = 3000) -> str:
        self._log.flush()
        return f"--- {self.name} log ---\n" + self.log_path.read_text(errors="replace")[-chars:]

    def check_running(self) -> None:
        code = self.popen.poll()
        assert code is None, f"{self.name} exited with {code}\n{self.log_tail()}"

    def stop(self) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=10)
        self._log.close()


def wait_until(what: str, predicate: Any, procs: list[Proc], timeout: float = STARTUP_S) -> Any:
    deadline = time.monotonic() + timeout
    last_error: Exception | None = None
    while time.monotonic() < deadline:
        for proc in procs:
            proc.check_running()
        try:
            result = predicate()
            if result:
                return result
        except (httpx.HTTPError, KeyError, TypeError, ValueError) as exc:
            last_error = exc
        time.sleep(0.25)
    logs = "\n".join(p.log_tail() for p in procs)
    pytest.fail(f"timed out waiting for {what} (last error: {last_error!r})\n{logs}")


def run_healthcheck(
    service: dict[str, Any], env: dict[str, str], replace: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run a compose `CMD python -c ...` healthcheck as written (with `replace` applied)."""
    test = service["healthcheck"]["test"]
    assert test[:3] == ["CMD", "python", "-c"], test
    code = test[3]
    for old, new in (replace or {}).items():
        assert old in code
        code = code.replace(old, new)
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )


@pytest.fixture
def checkpoint_dir(tmp_path: Path, compose: dict[str, Any], deploy: Any) -> Path:
    from trainer.export import export_random_checkpoint

    name = deploy.service_environment(compose["services"]["server"])["DIFFUSELOCO_CHECKPOINT"]
    directory = tmp_path / "checkpoints"
    directory.mkdir()
    export_random_checkpoint(directory / name, config="tiny")
    return directory


@pytest.fixture
def router_endpoint() -> Iterator[str]:
    """Stand-in for the `router` service: zenoh in router mode with deploy/zenoh/router.json5."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config_file = Path(__file__).resolve().parents[2] / "deploy" / "zenoh" / "router.json5"
    with open_session(ZenohConfig(mode="router", listen=(endpoint,), config_file=str(config_file))):
        yield endpoint


def test_router_server_and_robot_as_processes(
    compose: dict[str, Any], deploy: Any, checkpoint_dir: Path, router_endpoint: str, tmp_path: Path
) -> None:
    services = compose["services"]
    server_svc, robot_svc = services["server"], services["robot"]
    token = deploy.service_environment(server_svc)["DIFFUSELOCO_API_TOKEN"]
    robot_id = deploy.service_environment(robot_svc)["DIFFUSELOCO_ROBOT_ID"]
    host_dirs = {"./checkpoints": checkpoint_dir, "./deploy/zenoh": deploy.ZENOH_DIR}
    http_port = free_port()
    base = f"http://127.0.0.1:{http_port}"

    server_env = container_env(
        server_svc,
        deploy,
        endpoint=router_endpoint,
        volumes=volume_map(server_svc, deploy, host_dirs),
        http_port=http_port,
    )
    robot_env = container_env(
        robot_svc,
        deploy,
        endpoint=router_endpoint,
        volumes=volume_map(robot_svc, deploy, host_dirs),
    )
    assert server_env["DIFFUSELOCO_CHECKPOINT_DIR"] == str(checkpoint_dir)

    procs: list[Proc] = []
    try:
        server = Proc("server", server_svc["command"], server_env, tmp_path)
        procs.append(server)
        with httpx.Client(base_url=base, timeout=5.0) as http:
            wait_until("GET /health", lambda: http.get("/health").json()["status"] == "ok", procs)
            # The compose healthcheck of the server, as written but for the port.
            wait_until(
                "the server healthcheck",
                lambda: (
                    run_healthcheck(
                        server_svc, server_env, {"http://127.0.0.1:8000/": f"{base}/"}
                    ).returncode
                    == 0
                ),
                procs,
            )

            robot = Proc("robot", robot_svc["command"], robot_env, tmp_path)
            procs.append(robot)

            def robot_seen() -> dict[str, Any] | None:
                robots = {r["robot_id"]: r for r in http.get("/status").json()["robots"]}
                record = robots.get(robot_id)
                if record and record["telemetry_count"] > 0 and record["requests"] > 0:
                    return record
                return None

            record = wait_until(
                f"{robot_id}'s telemetry and inference requests at the server", robot_seen, procs
            )
            assert record["telemetry"]["robot_id"] == robot_id

            # The compose healthcheck of the robot (its liveliness token on the router).
            wait_until(
                "the robot healthcheck",
                lambda: run_healthcheck(robot_svc, robot_env).returncode == 0,
                procs,
                timeout=30,
            )

            # Goals: the token is required; with it, the goal reaches the robot.
            url = f"/robots/{robot_id}/goal"
            assert http.put(url, json=GOAL).status_code == 401
            assert (
                http.put(
                    url, json=GOAL, headers={"Authorization": "Bearer wrong-token-123"}
                ).status_code
                == 403
            )
            reply = http.put(url, json=GOAL, headers={"Authorization": f"Bearer {token}"})
            assert reply.status_code == 200, reply.text
            assert reply.json()["robot_id"] == robot_id

            def goal_applied() -> bool:
                robots = {r["robot_id"]: r for r in http.get("/status").json()["robots"]}
                goal = robots[robot_id]["telemetry"]["goal"]
                return all(abs(a - b) < 1e-4 for a, b in zip(goal, GOAL.values(), strict=True))

            wait_until(
                "the robot to report the new goal in its telemetry", goal_applied, procs, timeout=30
            )

            # Swap the checkpoint the way deploy/README.md shows: upload, then activate.
            from trainer.export import export_random_checkpoint

            upload = export_random_checkpoint(tmp_path / "my.onnx", config="tiny", seed=1)
            auth = {"Authorization": f"Bearer {token}"}
            with upload.open("rb") as fh:
                assert http.post("/checkpoints", files={"file": ("my.onnx", fh)}).status_code == 401
                fh.seek(0)
                reply = http.post("/checkpoints", files={"file": ("my.onnx", fh)}, headers=auth)
            assert reply.status_code == 201, reply.text
            name = reply.json()["name"]
            assert (checkpoint_dir / name).is_file() or (checkpoint_dir / f"{name}.onnx").is_file()
            reply = http.post(f"/checkpoints/{name}/activate", headers=auth, timeout=60.0)
            assert reply.status_code == 200, reply.text
            assert http.get("/status").json()["active_checkpoint"]["name"] == name
            for proc in procs:
                proc.check_running()
    finally:
        for proc in reversed(procs):
            proc.stop()
