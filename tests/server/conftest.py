"""Fixtures for server tests: checkpoints and in-process servers on loopback (the robot session is
in tests/conftest.py). Helpers live in tests/support (`servers`, `queries`, `onnx_models`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from server.runner import RunningServer
from tests.support.onnx_models import build_checkpoint
from tests.support.servers import server_starter

SERVER_ID = "srv-test"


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


@pytest.fixture
def server_factory(ckpt_dir: Path, zenoh_endpoint: str) -> Iterator[Callable[..., RunningServer]]:
    """Start servers (same checkpoint dir and Zenoh endpoint unless overridden); all stop at teardown."""
    with server_starter(ckpt_dir, zenoh_endpoint, SERVER_ID) as start:
        yield start


@pytest.fixture
def server(server_factory: Callable[..., RunningServer]) -> RunningServer:
    return server_factory()
