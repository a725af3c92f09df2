"""`diffuseloco serve` as a subprocess: refuses to start without a token, serves, exits cleanly on
SIGTERM; settings precedence; and the server never imports torch."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from pydantic import ValidationError

from server.config import ServerSettings
from server.process import free_port

CLI = [sys.executable, "-m", "diffuseloco_cli.main", "serve"]
REPO = Path(__file__).resolve().parents[2]


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DIFFUSELOCO_")}
    env.update(extra)
    return env


def test_refuses_to_start_without_token(ckpt_dir: Path) -> None:
    proc = subprocess.run(
        [*CLI, "--checkpoint-dir", str(ckpt_dir), "--http-port", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        env=_env(),
        cwd=REPO,
    )
    assert proc.returncode == 2
    assert "DIFFUSELOCO_API_TOKEN" in proc.stderr and "--insecure-local" in proc.stderr


def test_serves_and_stops_on_sigterm(ckpt_dir: Path) -> None:
    port = free_port()
    token = "cli-secret-token-42"
    proc = subprocess.Popen(
        [
            *CLI,
            "--checkpoint",
            "a.onnx",
            "--checkpoint-dir",
            str(ckpt_dir),
            "--http-port",
            str(port),
            "--zenoh-listen",
            f"tcp/127.0.0.1:{free_port()}",
            "--server-id",
            "cli-srv",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=_env(DIFFUSELOCO_API_TOKEN=token),
        cwd=REPO,
    )
    try:
        deadline = time.monotonic() + 30
        status = None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                status = httpx.get(f"http://127.0.0.1:{port}/status", timeout=1).json()
                break
            except httpx.HTTPError:
                time.sleep(0.1)
        assert status is not None and status["server_id"] == "cli-srv" and status["ready"]
        proc.send_signal(signal.SIGTERM)
        output, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, output
    assert "stopped" in output
    assert token not in output


def test_server_never_imports_torch() -> None:
    code = (
        "import sys, server.cli, server.runner, server.api, server.engine, server.checkpoints; "
        "import server.inference_service, server.config, server.onnx_standard; "
        "import server.iree_backend as ib; assert ib.available(); "  # the optional backend too
        "bad = [m for m in sys.modules if m == 'torch' or m.startswith('torch.')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_settings_precedence(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DIFFUSELOCO_API_TOKEN", "env-token-123")
    monkeypatch.setenv("DIFFUSELOCO_MAX_BATCH", "8")
    monkeypatch.setenv("DIFFUSELOCO_PROVIDERS", "cuda,cpu")
    settings = ServerSettings(max_batch=4)
    assert settings.max_batch == 4 and settings.providers == ("cuda", "cpu")
    assert settings.api_token is not None and "env-token-123" not in repr(settings)
    with pytest.raises(ValidationError, match="max_batch"):
        ServerSettings(max_batch=0)
    with pytest.raises(ValidationError, match="providers"):
        ServerSettings(providers="tpu")
    with pytest.raises(ValidationError, match="seed"):
        ServerSettings(seed=-1)
    with pytest.raises(ValidationError, match="whitespace"):
        ServerSettings(api_token="two words here")
    from_file = ServerSettings(api_token="secret-token-123\n")  # as a secret file holds it
    assert from_file.api_token is not None
    assert from_file.api_token.get_secret_value() == "secret-token-123"
    monkeypatch.delenv("DIFFUSELOCO_API_TOKEN")
    with pytest.raises(ValidationError, match="insecure-local"):
        ServerSettings()
    assert ServerSettings(insecure_local=True).api_token is None


def test_realtime_priority_applies_or_refuses_clearly() -> None:
    """In a child process (scheduling is per process): SCHED_FIFO where the system allows it,
    otherwise a ServerError that says what is missing. Both outcomes are checked for real."""
    code = (
        "import os\n"
        "from server.errors import ServerError\n"
        "from server.runner import set_realtime_priority\n"
        "try:\n"
        "    set_realtime_priority(7)\n"
        "except ServerError as exc:\n"
        "    print('refused', exc.reason)\n"
        "else:\n"
        "    print('fifo', os.sched_getscheduler(0) == os.SCHED_FIFO, os.sched_getparam(0).sched_priority)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    words = out.stdout.split()
    if words[0] == "fifo":
        assert words[1:] == ["True", "7"]
    else:
        assert words[0] == "refused" and "CAP_SYS_NICE" in out.stdout


def test_realtime_priority_range() -> None:
    assert ServerSettings(insecure_local=True).realtime_priority == 0
    with pytest.raises(ValidationError):
        ServerSettings(insecure_local=True, realtime_priority=100)
