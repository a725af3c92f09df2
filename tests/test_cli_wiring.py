"""diffuseloco_cli.wiring is the one place that wires the packages together: from a bare checkout
(no entry points, no install metadata consulted) `checkpoint:PATH` resolves both in process and
served, and nothing is registered before the command registers it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from server.engine import InferenceEngine

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "checkpoints" / "go1_walk.onnx"
HISTORY = InferenceEngine.from_path(CHECKPOINT).history  # what the policy must take from the file

CODE = f"""
import importlib.metadata

real_entry_points = importlib.metadata.entry_points

def no_entry_points(*args, **kwargs):
    if str(kwargs.get("group", "")).startswith("diffuseloco"):
        raise AssertionError("diffuseloco entry points were consulted")
    return real_entry_points(*args, **kwargs)

importlib.metadata.entry_points = no_entry_points

from sim.evaluation import policies

assert policies.registered_prefixes() == ("expert",), policies.registered_prefixes()
try:
    policies.served_policy("checkpoint:x.onnx")
except ValueError as exc:
    assert "PREFIX in []" in str(exc), exc
else:
    raise AssertionError("served before registration")

from diffuseloco_cli.wiring import register_components

register_components()
assert policies.registered_prefixes() == ("checkpoint", "expert")
policy = policies.resolve_policy("checkpoint:{CHECKPOINT}")
assert type(policy).__name__ == "EnginePolicy" and policy.history == {HISTORY}, policy
served = policies.served_policy("checkpoint:{CHECKPOINT}")
assert hasattr(served, "__enter__") and hasattr(served, "__exit__")
print("ok")
"""


def test_checkpoint_policies_are_registered_explicitly() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", CODE], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]
