"""Fixtures of the reliability suite: real tiny checkpoints, in-process and subprocess servers on
loopback, robot-side Zenoh sessions, and the report that collects the README numbers."""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from protocol.session import ZenohConfig, open_session
from server.process import ServerProcess, free_port
from tests.reliability.support import Report

TOKEN = "rel-token-7f3a9c2e51b84d06"  # distinctive, so a grep of logs and bodies finds any leak
REPO = Path(__file__).resolve().parents[2]
_REPORT = Report()


def pytest_terminal_summary(terminalreporter: Any) -> None:
    path = _REPORT.write()
    if path is None:
        return
    terminalreporter.section("reliability numbers")
    for section, values in sorted(_REPORT.sections.items()):
        terminalreporter.write_line(f"{section}: {values}")
    terminalreporter.write_line(f"(written to {path})")


@pytest.fixture(scope="session")
def report() -> Report:
    return _REPORT


@pytest.fixture(scope="session")
def tiny_checkpoints(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two real exported checkpoints (trainer's tiny config, h=8, n=4), different weights."""
    from trainer import export  # required (the `train` extra is in `dev`): a broken import fails

    out = tmp_path_factory.mktemp("tiny")
    a = export.export_random_checkpoint(out / "a.onnx", config="tiny", seed=0)
    b = export.export_random_checkpoint(out / "b.onnx", config="tiny", seed=1)
    return a, b


@pytest.fixture
def ckpt_dir(tmp_path: Path, tiny_checkpoints: tuple[Path, Path]) -> Path:
    directory = tmp_path / "checkpoints"
    directory.mkdir()
    for path in tiny_checkpoints:
        shutil.copy(path, directory / path.name)
    return directory


def settings_for(ckpt_dir: Path, endpoint: str, **overrides: Any) -> Any:
    from server.config import ServerSettings

    values: dict[str, Any] = {
        "checkpoint": "a.onnx",
        "checkpoint_dir": ckpt_dir,
        "http_port": 0,
        "zenoh_listen": endpoint,
        "api_token": TOKEN,
        "server_id": "srv-rel",
        "warmup_runs": 1,
    }
    values.update(overrides)
    if values.get("zenoh_mode") == "client":
        values.pop("zenoh_listen", None)
    return ServerSettings(**values)


@pytest.fixture
def server_factory(ckpt_dir: Path, zenoh_endpoint: str) -> Iterator[Callable[..., Any]]:
    """Start in-process servers (`start_server`); all stop at teardown."""
    from server.runner import start_server

    with contextlib.ExitStack() as stack:

        def start(**overrides: Any) -> Any:
            directory = overrides.pop("ckpt_dir", ckpt_dir)
            endpoint = overrides.pop("endpoint", zenoh_endpoint)
            return stack.enter_context(start_server(settings_for(directory, endpoint, **overrides)))

        yield start


@pytest.fixture
def robot_session(zenoh_connector: ZenohConfig) -> Iterator[Any]:
    with open_session(zenoh_connector) as session:
        yield session


def auth(token: str = TOKEN) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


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


@pytest.fixture
def server_process(ckpt_dir: Path, zenoh_endpoint: str, tmp_path: Path) -> Iterator[Any]:
    """Factory for `ServerProcess`es sharing this test's checkpoint dir and endpoint."""
    made: list[ServerProcess] = []

    def make(**flags: Any) -> ServerProcess:
        proc = serve_process(ckpt_dir, zenoh_endpoint, tmp_path / "server.log", **flags)
        made.append(proc)
        return proc

    yield make
    for proc in made:
        proc.stop()
