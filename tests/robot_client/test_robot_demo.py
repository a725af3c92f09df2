"""`diffuseloco demo` end to end (server child process, HTTP, Zenoh, one real-time robot), bounded."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.support import onnx_models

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


def test_demo_stages_every_shipped_checkpoint(tmp_path, monkeypatch) -> None:
    """All shipped checkpoints sit in the demo's folder, so the page can activate each one."""
    from robot_client.demo import stage_checkpoints

    monkeypatch.chdir(REPO)
    shipped = sorted(p.name for p in (REPO / "checkpoints").glob("*.onnx"))
    assert "go1_walk.onnx" in shipped and len(shipped) >= 2
    staged = tmp_path / "staged"
    staged.mkdir()
    extra = onnx_models.build_checkpoint(tmp_path / "mine.onnx", history=8)
    names = stage_checkpoints(extra, staged)
    assert names == sorted([*shipped, "mine.onnx"])
    assert sorted(p.name for p in staged.glob("*.onnx")) == names
    walk = (REPO / "checkpoints" / "go1_walk.onnx").read_bytes()
    assert (staged / "go1_walk.onnx").read_bytes() == walk
