"""`diffuseloco serve` as a child process: the one launcher used by the demo, remote evaluation,
scripts, bench and tests, plus the free-loopback-port and small JSON-over-HTTP helpers they share.

    server = ServerProcess("a.onnx", ckpt_dir, "tcp/127.0.0.1:7447", free_port(), token="t")
    server.start()          # waits for GET /ready; server.status holds GET /status
    ...
    server.stop()           # stop_signal, then SIGKILL after `timeout`

Standard library only, so a robot-side or bench process can use it without the server's deps.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def port_free(port: int) -> bool:
    """Whether `port` on 127.0.0.1 can be bound now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def http_json(
    method: str, url: str, token: str | None = None, body: Any = None, timeout: float = 5.0
) -> tuple[int, Any]:
    """One JSON request; returns (status, decoded body) for 2xx and HTTP errors alike. A connection
    failure raises (urllib.error.URLError, ConnectionError or TimeoutError)."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method)
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            return resp.status, json.loads(resp.read() or b"null")
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"null")


@dataclass
class ServerProcess:
    """One `diffuseloco serve` child; `start` again after `stop`/`kill` reuses the same ports and
    checkpoint directory (so the same active checkpoint), as a restarted deployment would."""

    checkpoint: str | Path  # a path, or a name inside checkpoint_dir
    checkpoint_dir: str | Path
    zenoh_listen: str
    http_port: int  # 0: the server picks one (then `url` is unknown; wait over Zenoh instead)
    token: str | None = None  # DIFFUSELOCO_API_TOKEN; None: inherit the environment's
    server_id: str | None = None
    log_level: str | None = None  # None: the CLI's default
    args: tuple[str, ...] = ()  # further `serve` options
    env: dict[str, str] = field(default_factory=dict)
    log_path: Path | None = None  # None: the child shares this process's stdout/stderr
    stop_signal: int = signal.SIGTERM
    proc: subprocess.Popen[bytes] | None = field(default=None, init=False)
    status: dict[str, Any] = field(default_factory=dict, init=False)  # GET /status once ready

    @classmethod
    def loopback(
        cls,
        checkpoint: str | Path,
        checkpoint_dir: str | Path,
        token: str,
        http_port: int = 0,
        zenoh_port: int = 0,
        server_id: str = "demo-server",
    ) -> ServerProcess:
        """The demo's server: loopback only, quiet (WARNING), stopped with SIGINT like Ctrl-C;
        a port of 0 means any free one."""
        return cls(
            checkpoint,
            checkpoint_dir,
            f"tcp/127.0.0.1:{zenoh_port or free_port()}",
            http_port or free_port(),
            token=token,
            server_id=server_id,
            log_level="WARNING",
            args=("--http-host", "127.0.0.1"),
            stop_signal=signal.SIGINT,
        )

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"

    def command(self) -> list[str]:
        cmd = [sys.executable, "-m", "diffuseloco_cli.main"]
        if self.log_level:
            cmd += ["--log-level", self.log_level]
        cmd += [
            "serve",
            "--checkpoint", str(self.checkpoint),
            "--checkpoint-dir", str(self.checkpoint_dir),
            "--http-port", str(self.http_port),
            "--zenoh-listen", self.zenoh_listen,
        ]  # fmt: skip
        if self.server_id:
            cmd += ["--server-id", self.server_id]
        return [*cmd, *self.args]

    def start(self, ready_timeout: float | None = 90.0) -> ServerProcess:
        """Start the child in this process's working directory (relative paths mean the same to
        both); unless `ready_timeout` is None, wait for it (see `wait_ready`)."""
        env = {**os.environ, **self.env}
        if self.token is not None:
            env["DIFFUSELOCO_API_TOKEN"] = self.token
        if self.log_path is None:
            self.proc = subprocess.Popen(self.command(), env=env)
        else:
            env["PYTHONUNBUFFERED"] = "1"  # the log is read while the server runs
            with self.log_path.open("ab") as log:
                self.proc = subprocess.Popen(
                    self.command(), env=env, stdout=log, stderr=subprocess.STDOUT
                )
        if ready_timeout is not None:
            self.wait_ready(ready_timeout)
        return self

    def wait_ready(self, timeout: float = 90.0) -> dict[str, Any]:
        """Poll `GET /ready` until 200; stores and returns `GET /status`. RuntimeError (with the
        log's tail) if the child exits first; RuntimeError after killing it if it stalls."""
        assert self.proc is not None, "start() first"
        deadline = time.monotonic() + timeout
        last: Any = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"the server exited with code {self.proc.returncode} before it was ready"
                    + self._log_tail()
                )
            try:
                code, last = http_json("GET", f"{self.url}/ready", timeout=1.0)
                if code == 200:
                    self.status = http_json("GET", f"{self.url}/status")[1]
                    return self.status
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                pass
            time.sleep(0.2)
        self.kill()
        raise RuntimeError(
            f"the server was not ready after {timeout:.0f} s: {last}" + self._log_tail()
        )

    def stop(self, timeout: float = 15.0) -> None:
        """Send `stop_signal` (a clean shutdown); SIGKILL if it has not exited after `timeout`."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(self.stop_signal)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                logger.warning("server did not stop in %.0f s; killing it", timeout)
                self.kill()

    def kill(self) -> None:
        """SIGKILL (a crash, as the fault tests want it) and reap."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def log(self) -> str:
        """The child's log so far ("" without a log file)."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        return self.log_path.read_text(errors="replace")

    def _log_tail(self) -> str:
        tail = self.log()[-2000:]
        return f"; log tail:\n{tail}" if tail else ""
