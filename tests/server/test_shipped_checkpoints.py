"""Every checkpoint the repository ships loads through the server's validation and answers
sensibly: a broken or mismatched file in checkpoints/ fails here, not on a robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from protocol import spaces
from server.engine import InferenceEngine

CHECKPOINTS = Path(__file__).resolve().parents[2] / "checkpoints"
SHIPPED = sorted(CHECKPOINTS.glob("*.onnx"))
HOME = np.tile([0.0, 0.9, -1.8], 4).astype(np.float32)  # the Go1 stand, per leg


def _standing_inputs(engine: InferenceEngine, vx: float) -> tuple[np.ndarray, ...]:
    h = engine.history
    states = np.zeros((1, h, spaces.STATE_DIM), np.float32)
    states[:, :, : spaces.NUM_JOINTS] = HOME
    states[:, :, 2 * spaces.NUM_JOINTS + 2] = -1.0  # projected gravity of a level base
    actions = np.broadcast_to(HOME, (1, h, spaces.ACTION_DIM)).copy()
    goal = engine.default_goal.copy()
    goal[0] = vx
    goals = np.broadcast_to(goal, (1, h, spaces.GOAL_DIM)).copy()
    noise = np.random.default_rng(0).standard_normal((1, *engine.noise_shape), dtype=np.float32)
    return states, actions, goals, noise


def test_the_default_and_its_variants_ship() -> None:
    names = {p.name for p in SHIPPED}
    assert {
        "go1_walk.onnx",
        "go1_walk_int8.onnx",
        "go1_walk_tf_rhc.onnx",
        "go1_multiskill.onnx",
    } <= names


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_checkpoint_loads_and_answers_near_the_stand(path: Path) -> None:
    engine = InferenceEngine.from_path(path)
    plan = engine.infer(*_standing_inputs(engine, vx=0.3))
    assert plan.shape == (1, engine.horizon, spaces.ACTION_DIM)
    assert np.isfinite(plan).all()
    # Joint targets of a walking Go1 stay within ~1 rad of the stand.
    assert np.abs(plan - HOME).max() < 1.0


def test_int8_checkpoint_stays_close_to_its_fp32_twin() -> None:
    fp32 = InferenceEngine.from_path(CHECKPOINTS / "go1_walk.onnx")
    int8 = InferenceEngine.from_path(CHECKPOINTS / "go1_walk_int8.onnx")
    assert int8.metadata["weights"] == "int8"
    for key in ("train_config", "dataset_fingerprint", "sampler", "sampling_steps"):
        assert int8.metadata[key] == fp32.metadata[key], key
    inputs = _standing_inputs(fp32, vx=0.5)
    assert np.abs(int8.infer(*inputs) - fp32.infer(*inputs)).max() < 0.1
