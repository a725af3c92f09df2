"""The engine's IREE backend (server.iree_backend): same actions as ONNX Runtime, cached compiles.

The `iree` extra is part of `dev`, which CI installs: these tests fail, not skip, without it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from server import iree_backend
from server.config import ServerSettings
from server.engine import EngineConfig, InferenceEngine
from server.errors import CheckpointError

SIZES = (1, 2)


def _config(cache: Path) -> EngineConfig:
    return EngineConfig(
        backend="iree", iree_batch_sizes=SIZES, iree_cache_dir=str(cache), warmup_runs=1
    )


@pytest.fixture(scope="module")
def compiled(tiny_checkpoint: Path, tmp_path_factory: pytest.TempPathFactory):
    """(IREE engine, ORT engine, cache dir) on the real tiny export; compiled once (~30 s)."""
    cache = tmp_path_factory.mktemp("iree-cache")
    engine = InferenceEngine.from_path(tiny_checkpoint, _config(cache))
    return engine, InferenceEngine.from_path(tiny_checkpoint, EngineConfig(warmup_runs=1)), cache


def test_same_actions_as_onnx_runtime(compiled) -> None:
    """Batch 5 runs as compiled pieces 2 + 2 + 1; every row as ORT computes it."""
    iree, ort_engine, _ = compiled
    assert iree.iree is not None and iree.providers == ["IREE llvm-cpu local-sync (batch 1,2)"]
    for batch in (1, 2, 5):
        inputs = ort_engine._smoke_inputs(batch)
        rng = np.random.default_rng(batch)
        states = inputs[0] + rng.normal(0, 0.3, inputs[0].shape).astype(np.float32)
        want = ort_engine.infer(states, *inputs[1:])
        got = iree.infer(states, *inputs[1:])
        assert got.shape == want.shape == (batch, iree.horizon, 12) and got.dtype == np.float32
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    assert not np.allclose(got[0], got[1])  # the rows are different robots


def test_compiled_modules_are_cached_by_checkpoint_hash(
    compiled, tiny_checkpoint: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import hashlib

    _, _, cache = compiled
    digest = hashlib.sha256(tiny_checkpoint.read_bytes()).hexdigest()
    files = sorted(p.name for p in cache.iterdir())
    assert [f.split("-b")[0] for f in files] == [digest] * len(SIZES)
    assert [f.split("-")[1] for f in files] == [f"b{b}" for b in SIZES]

    def no_compiler(*args: object, **kwargs: object) -> bytes:
        raise AssertionError("compiled again although the cache holds this checkpoint")

    monkeypatch.setattr(iree_backend, "compile_module", no_compiler)
    again = InferenceEngine.from_path(tiny_checkpoint, _config(cache))
    assert again.iree is not None


def test_unsupported_graph_is_a_checkpoint_error(tmp_path: Path) -> None:
    from trainer.export import export_random_checkpoint

    int8 = export_random_checkpoint(tmp_path / "int8.onnx", "tiny", weights="int8")
    with pytest.raises(CheckpointError, match="IREE cannot compile.*MatMulNBits"):
        InferenceEngine.from_path(int8, _config(tmp_path / "cache"))


def test_missing_extra_is_a_checkpoint_error(
    tiny_checkpoint: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(iree_backend, "available", lambda: False)
    with pytest.raises(CheckpointError, match="pip install -e .\\[iree\\]"):
        InferenceEngine.from_path(tiny_checkpoint, _config(tmp_path))


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [({"backend": "tvm"}, "`backend`"), ({"iree_batch_sizes": (2, 4)}, "including 1")],
)
def test_config_is_validated(kwargs: dict, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        EngineConfig(**kwargs)


def test_server_settings_reach_the_engine_config() -> None:
    settings = ServerSettings(insecure_local=True, backend="iree", iree_batch_sizes="1,8,32")
    config = settings.engine_config()
    assert (config.backend, config.iree_batch_sizes) == ("iree", (1, 8, 32))
    assert ServerSettings(insecure_local=True).engine_config().backend == "onnxruntime"


def test_shipped_default_checkpoint_runs_the_same(tmp_path: Path) -> None:
    """The trained go1_walk.onnx (real weights), batch 3 as three compiled batch-1 calls."""
    shipped = Path(__file__).resolve().parents[2] / "checkpoints" / "go1_walk.onnx"
    config = EngineConfig(backend="iree", iree_cache_dir=str(tmp_path), warmup_runs=0)
    iree = InferenceEngine.from_path(shipped, config)
    ort_engine = InferenceEngine.from_path(shipped, EngineConfig(warmup_runs=0))
    states, actions, goals, noise = ort_engine._smoke_inputs(3)
    states = states + np.random.default_rng(0).normal(0, 0.3, states.shape).astype(np.float32)
    want = ort_engine.infer(states, actions, goals, noise)
    np.testing.assert_allclose(iree.infer(states, actions, goals, noise), want, rtol=0, atol=1e-5)
