"""Fixtures of the reliability suite: real tiny checkpoints, in-process and subprocess servers on
loopback, robot-side Zenoh sessions, and the report that collects the README numbers."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from protocol.session import ZenohConfig, open_session
from tests.conftest import free_tcp_port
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


class ServerProcess:
    """`diffuseloco serve` as a child process (what a deployment runs), logs to a file."""

    def __init__(self, ckpt_dir: Path, zenoh_listen: str, log_path: Path, **flags: Any) -> None:
        self.ckpt_dir, self.zenoh_listen, self.log_path = ckpt_dir, zenoh_listen, log_path
        self.http_port = flags.pop("http_port", None) or free_tcp_port()
        self.flags = flags
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"

    def start(self, wait: float = 90.0) -> ServerProcess:
        args = [
            sys.executable,
            "-m",
            "diffuseloco_cli.main",
            "--log-level",
            "DEBUG",
            "serve",
            "--checkpoint-dir",
            str(self.ckpt_dir),
            "--checkpoint",
            "a.onnx",
            "--http-port",
            str(self.http_port),
            "--zenoh-listen",
            self.zenoh_listen,
            "--server-id",
            "srv-proc",
        ]
        for name, value in self.flags.items():
            args += [f"--{name.replace('_', '-')}", str(value)]
        env = {
            **os.environ,
            "DIFFUSELOCO_API_TOKEN": TOKEN,
            "DIFFUSELOCO_WARMUP_RUNS": "1",
            "PYTHONUNBUFFERED": "1",
        }
        log = self.log_path.open("ab")
        self.proc = subprocess.Popen(args, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT)
        log.close()
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"server exited with {self.proc.returncode}: {self.log()[-2000:]}"
                )
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"{self.url}/ready", timeout=1.0).status_code == 200:
                    return self
            time.sleep(0.2)
        raise TimeoutError(f"server not ready in {wait} s: {self.log()[-2000:]}")

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.kill()

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""


@pytest.fixture
def server_process(ckpt_dir: Path, zenoh_endpoint: str, tmp_path: Path) -> Iterator[Any]:
    """Factory for `ServerProcess`es sharing this test's checkpoint dir and endpoint."""
    made: list[ServerProcess] = []

    def make(**flags: Any) -> ServerProcess:
        proc = ServerProcess(ckpt_dir, zenoh_endpoint, tmp_path / "server.log", **flags)
        made.append(proc)
        return proc

    yield make
    for proc in made:
        proc.stop()
