"""`diffuseloco demo` end to end (server child process, HTTP, Zenoh, one real-time robot), bounded."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("onnxruntime")
onnx_models = pytest.importorskip("tests.server.onnx_models")

REPO = Path(__file__).resolve().parents[2]


def test_demo_runs_and_prints_a_summary(tmp_path) -> None:
    ckpt = onnx_models.build_checkpoint(tmp_path / "fake.onnx", history=8)
    cmd = [sys.executable, "-m", "diffuseloco_cli.main", "--log-level", "ERROR", "demo"]
    cmd += ["--checkpoint", str(ckpt), "--duration", "3", "--http-port", "0", "--zenoh-port", "0"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout
    assert "API token" in out and "curl -X PUT" in out and "/robots/go1/goal" in out
    assert "robot go1: 150 ticks" in out
    assert "checkpoints ['" in out  # replies from the server arrived
    assert "last goal [0.5, 0.0, 0.27]" in out  # the first goal went through the control surface
