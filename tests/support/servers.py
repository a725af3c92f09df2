"""Building blocks of the server fixtures: the test token, server settings, `diffuseloco serve` as
a child process, and a fake robot's presence and telemetry on Zenoh."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from protocol import KeySpace, encode
from protocol.messages import Telemetry
from server.config import ServerSettings
from server.process import ServerProcess, free_port
from server.runner import RunningServer, start_server

TOKEN = "rel-token-7f3a9c2e51b84d06"  # distinctive, so a grep of logs and bodies finds any leak


def auth(token: str = TOKEN) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def server_settings(ckpt_dir: Path, endpoint: str, **overrides: Any) -> ServerSettings:
    """An in-process server on `a.onnx` in `ckpt_dir`, listening on `endpoint`, any HTTP port;
    `overrides` are `ServerSettings` fields (`server_id` is each suite's own)."""
    values: dict[str, Any] = {
        "checkpoint": "a.onnx",
        "checkpoint_dir": ckpt_dir,
        "http_port": 0,
        "zenoh_listen": endpoint,
        "api_token": TOKEN,
        "warmup_runs": 1,
    }
    values.update(overrides)
    if values.get("zenoh_mode") == "client":
        values.pop("zenoh_listen", None)
    return ServerSettings(**values)


@contextlib.contextmanager
def server_starter(
    ckpt_dir: Path, endpoint: str, server_id: str
) -> Iterator[Callable[..., RunningServer]]:
    """`start(**overrides)` starts an in-process server (`ckpt_dir` and `endpoint` may be
    overridden too); every one started stops when the block ends."""
    with contextlib.ExitStack() as stack:

        def start(**overrides: Any) -> RunningServer:
            directory = overrides.pop("ckpt_dir", ckpt_dir)
            at = overrides.pop("endpoint", endpoint)
            settings = server_settings(directory, at, **{"server_id": server_id, **overrides})
            return stack.enter_context(start_server(settings))

        yield start


def serve_process(ckpt_dir: Path, zenoh_listen: str, log_path: Path, **flags: Any) -> ServerProcess:
    """`diffuseloco serve` as a child process (what a deployment runs) on `a.onnx`, at DEBUG, logs
    to a file; `flags` become `--name value` options (`http_port` defaults to a free port)."""
    http_port = flags.pop("http_port", None) or free_port()
    args = [a for name, value in flags.items() for a in (f"--{name.replace('_', '-')}", str(value))]
    return ServerProcess(
        "a.onnx",
        ckpt_dir,
        zenoh_listen,
        http_port,
        token=TOKEN,
        server_id="srv-proc",
        log_level="DEBUG",
        args=tuple(args),
        env={"DIFFUSELOCO_WARMUP_RUNS": "1"},
        log_path=log_path,
    )


def declare_robot(session: Any, robot_id: str) -> Any:
    """Hold `robot_id`'s liveliness token as a robot does (the server lists only such robots).
    Keep the returned token referenced for as long as the robot should be present."""
    return session.liveliness().declare_token(KeySpace().robot_alive(robot_id))


def publish_telemetry(
    session: Any,
    robot_id: str,
    *,
    vx: float = 0.3,
    goal_vx: float = 0.4,
    mode: str = "policy",
    latency_ms: float = 3.0,
    tick: int = 1,
) -> None:
    """Publish one robot telemetry sample the way a robot would."""
    telemetry = Telemetry(
        robot_id=robot_id,
        tick=tick,
        time=time.time(),
        base_lin_vel=np.array([vx, 0.0, 0.0], np.float32),
        base_ang_vel=np.array([0.0, 0.0, 0.1], np.float32),
        goal=np.array([goal_vx, 0.0, 0.27], np.float32),
        contacts=[True, False, False, True],
        mode=mode,
        latency_ms=latency_ms,
        deadline_misses=0,
    )
    session.put(KeySpace().telemetry(robot_id), encode(telemetry))
