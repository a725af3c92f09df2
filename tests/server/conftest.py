"""Fixtures for server tests: checkpoints, an in-process server on loopback, robot-side helpers."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from protocol import ErrorReply, InferenceReply, InferenceRequest, KeySpace, decode, encode
from protocol.session import ZenohConfig, open_session
from server.config import ServerSettings
from server.runner import RunningServer, start_server
from tests.server.onnx_models import build_checkpoint

TOKEN = "test-token-0123456789"


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real exported checkpoint (trainer's tiny config), built once per session."""
    from trainer import export  # required (the `train` extra is in `dev`): a broken import fails

    return export.export_random_checkpoint(
        tmp_path_factory.mktemp("tiny") / "tiny.onnx", config="tiny"
    )


@pytest.fixture
def ckpt_dir(tmp_path: Path) -> Path:
    """A checkpoint directory holding two valid fake checkpoints (`a.onnx`, `b.onnx`, h=4)."""
    directory = tmp_path / "checkpoints"
    directory.mkdir()
    build_checkpoint(directory / "a.onnx", seed=0)
    build_checkpoint(directory / "b.onnx", seed=1)
    return directory


def make_settings(ckpt_dir: Path, endpoint: str, **overrides: Any) -> ServerSettings:
    values: dict[str, Any] = {
        "checkpoint": "a.onnx",
        "checkpoint_dir": ckpt_dir,
        "http_port": 0,
        "zenoh_listen": endpoint,
        "api_token": TOKEN,
        "server_id": "srv-test",
        "warmup_runs": 1,
        "max_wait_ms": 1.0,
    }
    values.update(overrides)
    return ServerSettings(**values)


@pytest.fixture
def server_factory(ckpt_dir: Path, zenoh_endpoint: str) -> Iterator[Callable[..., RunningServer]]:
    """Start servers (same checkpoint dir and Zenoh endpoint unless overridden); all stop at teardown."""
    with contextlib.ExitStack() as stack:

        def start(**overrides: Any) -> RunningServer:
            settings = make_settings(
                overrides.pop("ckpt_dir", ckpt_dir), zenoh_endpoint, **overrides
            )
            return stack.enter_context(start_server(settings))

        yield start


@pytest.fixture
def server(server_factory: Callable[..., RunningServer]) -> RunningServer:
    return server_factory()


@pytest.fixture
def robot_session(zenoh_connector: ZenohConfig) -> Iterator[Any]:
    """A robot-side Zenoh session connected to the test's endpoint."""
    with open_session(zenoh_connector) as session:
        yield session


def auth(token: str = TOKEN) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def make_request(
    robot_id: str = "r1", seq: int = 1, history: int = 4, deadline_s: float = 5.0, seed: int = 0
) -> InferenceRequest:
    rng = np.random.default_rng(seed)
    now = time.time()
    goals = np.tile(np.array([0.2, 0.0, 0.27], np.float32), (history, 1))
    return InferenceRequest(
        robot_id=robot_id,
        seq=seq,
        tick=seq + 100,
        sent_at=now,
        deadline=now + deadline_s,
        states=rng.normal(0, 0.1, (history, 30)).astype(np.float32),
        actions=rng.normal(0, 0.1, (history, 12)).astype(np.float32),
        goals=goals,
    )


def send(session: Any, key: str, payload: bytes, timeout: float = 3.0) -> Any:
    """Fire one query (BEST_MATCHING, no consolidation); iterate the handler for the replies."""
    return session.get(
        key,
        payload=payload,
        target=zenoh.QueryTarget.BEST_MATCHING,
        consolidation=zenoh.ConsolidationMode.NONE,
        timeout=timeout,
    )


def parse(reply: Any) -> InferenceReply | ErrorReply:
    if reply.ok is not None:
        return decode(reply.ok.payload.to_bytes(), InferenceReply)
    return decode(reply.err.payload.to_bytes(), ErrorReply)


def ask(
    session: Any, keys: KeySpace, request: InferenceRequest, timeout: float = 3.0
) -> list[InferenceReply | ErrorReply]:
    return [parse(r) for r in send(session, keys.infer(request.robot_id), encode(request), timeout)]


def wait_for_server(
    session: Any, keys: KeySpace, robot_id: str = "warmup", timeout: float = 10.0
) -> None:
    """Right after connecting, a get may find no route yet: retry until a reply arrives."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if ask(session, keys, make_request(robot_id), timeout=0.5):
            return
        time.sleep(0.05)
    raise TimeoutError("no inference server answered")


def wait_until(predicate: Callable[[], Any], timeout: float = 5.0, period: float = 0.02) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise TimeoutError("condition not met in time")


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
    from protocol.messages import Telemetry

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
