"""Fixtures of the reliability suite: real tiny checkpoints, in-process and subprocess servers on
loopback, robot-side Zenoh sessions, and the report that collects the README numbers. Helpers
live in tests/support (`servers`, `queries`, `report`); the load generator is
`robot_client/request_stream.py`."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from server.process import ServerProcess
from tests.support.report import Report
from tests.support.servers import serve_process, server_starter

SERVER_ID = "srv-rel"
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


@pytest.fixture
def server_factory(ckpt_dir: Path, zenoh_endpoint: str) -> Iterator[Callable[..., Any]]:
    """Start in-process servers (`start_server`); all stop at teardown."""
    with server_starter(ckpt_dir, zenoh_endpoint, SERVER_ID) as start:
        yield start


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
