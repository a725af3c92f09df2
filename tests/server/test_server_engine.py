"""Unit tests of the inference engine: validation at load, batching, noise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server.engine import EngineConfig, InferenceEngine, NoiseSource, resolve_providers
from server.errors import CheckpointError
from server.metadata import read_metadata_props
from tests.support.onnx_models import build_checkpoint, default_metadata


def _inputs(engine: InferenceEngine, batch: int, seed: int = 0) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    h = engine.history
    return (
        rng.normal(0, 0.2, (batch, h, 30)).astype(np.float32),
        rng.normal(0, 0.2, (batch, h, 12)).astype(np.float32),
        np.tile(engine.default_goal, (batch, h, 1)),
        rng.standard_normal((batch, *engine.noise_shape), dtype=np.float32),
    )


def test_loads_valid_checkpoint(tmp_path: Path) -> None:
    engine = InferenceEngine.from_path(
        build_checkpoint(tmp_path / "a.onnx"), EngineConfig(warmup_runs=1)
    )
    assert (engine.history, engine.horizon, engine.sampling_steps) == (4, 4, 3)
    assert len(engine.checkpoint_id) == 16
    assert engine.providers[-1] == "CPUExecutionProvider"
    out = engine.infer(*_inputs(engine, 3))
    assert out.shape == (3, 4, 12) and out.dtype == np.float32 and np.isfinite(out).all()


def _bad(tmp_path: Path, **kwargs: object) -> Path:
    return build_checkpoint(tmp_path / "bad.onnx", **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"graph_history": 6}, "axis 1 is 6"),
        ({"state_dim": 31}, "axis 2 is 31"),
        ({"output_nan": True}, "NaN"),
        ({"input_names": ("states", "action_history", "goal_history", "noise")}, "graph inputs"),
        ({"metadata": {**default_metadata(), "state_dim": 29}}, "`state_dim` must be 30"),
        ({"metadata": {**default_metadata(), "history": 0}}, "`history`"),
        ({"metadata": {**default_metadata(), "protocol_version": 99}}, "protocol_version"),
        ({"metadata": {**default_metadata(), "sampler": "magic"}}, "sampler"),
        (
            {
                "metadata": {
                    **default_metadata(),
                    "goal_ranges": {"vx": [1, 0], "yaw_rate": [0, 1], "height": [0.2, 0.3]},
                }
            },
            "goal_ranges.vx",
        ),
        (
            {
                "metadata": {
                    **default_metadata(),
                    "default_goal": {"vx": 5.0, "yaw_rate": 0, "height": 0.27},
                }
            },
            "default_goal.vx",
        ),
        (
            {"metadata": {k: v for k, v in default_metadata().items() if k != "horizon"}},
            "missing keys ['horizon']",
        ),
        ({"metadata": {**default_metadata(), "sampling_steps": 5}}, "axis 1 is 3"),
    ],
)
def test_rejects_mismatched_checkpoint(tmp_path: Path, kwargs: dict, needle: str) -> None:
    with pytest.raises(CheckpointError) as info:
        InferenceEngine.from_path(_bad(tmp_path, **kwargs))
    assert needle in info.value.reason


@pytest.mark.parametrize("data", [b"", b"not an onnx model at all", b"\x08\x07" * 100])
def test_rejects_garbage(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "garbage.onnx"
    path.write_bytes(data)
    with pytest.raises(CheckpointError):
        InferenceEngine.from_path(path)
    with pytest.raises(CheckpointError):
        read_metadata_props(data)


def test_truncated_checkpoint_rejected(tmp_path: Path) -> None:
    data = build_checkpoint(tmp_path / "a.onnx").read_bytes()
    (tmp_path / "t.onnx").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError):
        InferenceEngine.from_path(tmp_path / "t.onnx")


def test_metadata_read_without_session(tmp_path: Path) -> None:
    props = read_metadata_props(build_checkpoint(tmp_path / "a.onnx").read_bytes())
    assert "diffuseloco" in props


def test_batched_equals_unbatched(tmp_path: Path) -> None:
    engine = InferenceEngine.from_path(build_checkpoint(tmp_path / "a.onnx"))
    states, actions, goals, noise = _inputs(engine, 5)
    batched = engine.infer(states, actions, goals, noise)
    single = np.stack(
        [engine.infer_one(states[i], actions[i], goals[i], noise[i]) for i in range(5)]
    )
    np.testing.assert_allclose(batched, single, rtol=1e-6, atol=1e-6)


def test_real_exported_checkpoint(tiny_checkpoint: Path) -> None:
    """The trainer's real export loads, and batching changes nothing for the same noise."""
    engine = InferenceEngine.from_path(tiny_checkpoint, EngineConfig(warmup_runs=1))
    states, actions, goals, noise = _inputs(engine, 4)
    batched = engine.infer(states, actions, goals, noise)
    single = np.stack(
        [engine.infer_one(states[i], actions[i], goals[i], noise[i]) for i in range(4)]
    )
    assert np.isfinite(batched).all()
    np.testing.assert_allclose(batched, single, rtol=1e-4, atol=1e-5)


def test_wrong_input_shape_is_value_error(tmp_path: Path) -> None:
    engine = InferenceEngine.from_path(build_checkpoint(tmp_path / "a.onnx"))
    states, actions, goals, noise = _inputs(engine, 2)
    with pytest.raises(ValueError, match="state_history"):
        engine.infer(states[:, :3], actions, goals, noise)


def test_noise_is_a_function_of_seed_robot_and_seq() -> None:
    a, b = NoiseSource(seed=7), NoiseSource(seed=7)
    x = a.draw("r1", 5, (3, 4, 12))
    assert np.array_equal(x, b.draw("r1", 5, (3, 4, 12)))  # any replica, any time
    assert not np.array_equal(x, a.draw("r1", 6, (3, 4, 12)))
    assert not np.array_equal(x, a.draw("r2", 5, (3, 4, 12)))
    assert not np.array_equal(x, NoiseSource(seed=8).draw("r1", 5, (3, 4, 12)))
    assert x.dtype == np.float32
    with pytest.raises(ValueError, match="seed"):  # numpy would refuse it at the first request
        NoiseSource(seed=-1)


def test_provider_fallback_keeps_cpu() -> None:
    assert resolve_providers(("tensorrt", "cuda", "cpu"))[-1] == "CPUExecutionProvider"
    with pytest.raises(ValueError, match="providers"):
        EngineConfig(providers=("tpu",))
