"""Fixtures for server tests: checkpoints, an in-process server on loopback, a robot session.
Helpers live in tests/support (`servers`, `queries`, `onnx_models`)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from server.runner import RunningServer, start_server
from tests.support.onnx_models import build_checkpoint
from tests.support.servers import server_settings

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
    with contextlib.ExitStack() as stack:

        def start(**overrides: Any) -> RunningServer:
            directory = overrides.pop("ckpt_dir", ckpt_dir)
            settings = server_settings(
                directory, zenoh_endpoint, **{"server_id": SERVER_ID, **overrides}
            )
            return stack.enter_context(start_server(settings))

        yield start


@pytest.fixture
def server(server_factory: Callable[..., RunningServer]) -> RunningServer:
    return server_factory()
