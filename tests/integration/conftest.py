"""A real `diffuseloco serve` process on loopback with the shipped checkpoint."""

from __future__ import annotations

import secrets
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from robot_client.demo import free_port, start_server_process, stop_process, wait_ready

SHIPPED = Path(__file__).resolve().parents[2] / "checkpoints" / "go1_walk.onnx"


@dataclass
class ServerProcess:
    """A server subprocess that a test may kill and start again on the same ports and directory."""

    checkpoint: Path
    checkpoint_dir: Path
    endpoint: str
    http_port: int
    token: str
    proc: subprocess.Popen | None = None
    status: dict | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"

    def start(self) -> None:
        self.proc = start_server_process(
            self.checkpoint, self.http_port, self.endpoint, self.token, str(self.checkpoint_dir)
        )
        self.status = wait_ready(self.url, self.proc, timeout=120.0)

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def stop(self) -> None:
        if self.proc is not None:
            stop_process(self.proc)


@pytest.fixture
def shipped_server(tmp_path) -> Iterator[ServerProcess]:
    if not SHIPPED.is_file():
        pytest.fail(f"the shipped checkpoint {SHIPPED} is missing")
    server = ServerProcess(
        checkpoint=SHIPPED,
        checkpoint_dir=tmp_path / "ckpts",
        endpoint=f"tcp/127.0.0.1:{free_port()}",
        http_port=free_port(),
        token=secrets.token_urlsafe(16),
    )
    server.start()
    try:
        yield server
    finally:
        server.stop()
