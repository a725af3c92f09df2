"""A real `diffuseloco serve` process on loopback with the shipped checkpoint."""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from pathlib import Path

import pytest

from server.process import ServerProcess

SHIPPED = Path(__file__).resolve().parents[2] / "checkpoints" / "go1_walk.onnx"


@pytest.fixture
def shipped_server(tmp_path) -> Iterator[ServerProcess]:
    """A server a test may kill and start again on the same ports and directory."""
    if not SHIPPED.is_file():
        pytest.fail(f"the shipped checkpoint {SHIPPED} is missing")
    server = ServerProcess.loopback(SHIPPED, tmp_path / "ckpts", secrets.token_urlsafe(16))
    server.start(ready_timeout=120.0)
    try:
        yield server
    finally:
        server.stop()
