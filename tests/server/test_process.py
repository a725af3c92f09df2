"""`server.process`: the one launcher of `diffuseloco serve` children and its port helpers."""

from __future__ import annotations

import signal
import socket
import sys
from pathlib import Path

import pytest

from server.process import ServerProcess, free_port, port_free


def test_free_port_is_bindable_and_port_free_sees_a_listener() -> None:
    port = free_port()
    assert port_free(port)
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", port))
        sock.listen()
        assert not port_free(port)


def test_command_line_and_loopback_defaults(tmp_path: Path) -> None:
    server = ServerProcess.loopback("a.onnx", tmp_path, "tok", http_port=8123, zenoh_port=7999)
    assert server.command() == [
        sys.executable, "-m", "diffuseloco_cli.main", "--log-level", "WARNING", "serve",
        "--checkpoint", "a.onnx", "--checkpoint-dir", str(tmp_path), "--http-port", "8123",
        "--zenoh-listen", "tcp/127.0.0.1:7999", "--server-id", "demo-server",
        "--http-host", "127.0.0.1",
    ]  # fmt: skip
    assert server.url == "http://127.0.0.1:8123" and server.stop_signal == signal.SIGINT
    bare = ServerProcess("b.onnx", tmp_path, "tcp/127.0.0.1:1", 0, args=("--workers", "2"))
    assert "--log-level" not in bare.command() and "--server-id" not in bare.command()
    assert bare.command()[-2:] == ["--workers", "2"]


def test_a_server_that_exits_is_reported_with_its_log(tmp_path: Path) -> None:
    server = ServerProcess(
        "missing.onnx",
        tmp_path,
        f"tcp/127.0.0.1:{free_port()}",
        free_port(),
        token="t" * 24,
        log_path=tmp_path / "server.log",
    )
    with pytest.raises(RuntimeError, match=r"exited with code [1-9]\d*.*log tail") as err:
        server.start(ready_timeout=60.0)
    assert "missing.onnx" in str(err.value)
    server.stop()  # already gone: a no-op
