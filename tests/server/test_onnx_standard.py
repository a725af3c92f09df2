"""The contrib-free rewrite of checkpoint graphs (server.onnx_standard): same function, no contrib op."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from protocol import spaces
from server.onnx_standard import MS_DOMAIN, UnsupportedGraph, to_standard


def _session(model: onnx.ModelProto) -> ort.InferenceSession:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    # No graph optimization: ORT would fuse the standard ops back into its contrib kernels.
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    return ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])


def _feeds(model: onnx.ModelProto, batch: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(batch)
    shapes = {
        i.name: [batch, *(d.dim_value for d in i.type.tensor_type.shape.dim[1:])]
        for i in model.graph.input
    }
    return {k: rng.normal(0, 0.5, shapes[k]).astype(np.float32) for k in spaces.ONNX_INPUTS}


def _assert_same_function(original: onnx.ModelProto, standard: onnx.ModelProto) -> None:
    assert {n.domain for n in standard.graph.node} <= {""}
    assert {o.domain for o in standard.opset_import} <= {"", "ai.onnx"}
    a, b = _session(original), _session(standard)
    for batch in (1, 3):
        feeds = _feeds(original, batch)
        want, got = a.run(["actions"], feeds)[0], b.run(["actions"], feeds)[0]
        assert np.abs(want).max() > 0.1  # a real output, not a constant
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)


def test_product_graph_keeps_its_function(tiny_checkpoint: Path) -> None:
    """The export's default graph: Attention, MultiHeadAttention (past keys) and Gelu."""
    original = onnx.load(str(tiny_checkpoint))
    contrib = {n.op_type for n in original.graph.node if n.domain == MS_DOMAIN}
    assert contrib == {"Attention", "MultiHeadAttention", "Gelu"}  # what the rewrite covers
    standard = to_standard(original)
    _assert_same_function(original, standard)
    assert standard.metadata_props == original.metadata_props  # still a valid checkpoint


def test_matmul_attention_form_keeps_its_function() -> None:
    """The fused graph's other attention form: FusedMatMul (transB) instead of contrib attention."""
    from trainer.export import random_policy
    from trainer.onnx_optimize import FusionOptions, build_fused_model

    policy = random_policy("tiny", seed=1)
    model = build_fused_model(
        policy, "ddpm", policy.sampling_steps(), FusionOptions("matmul", "matmul")
    )
    assert "FusedMatMul" in {n.op_type for n in model.graph.node}
    _assert_same_function(model, to_standard(model))


def test_unsupported_contrib_op_is_refused(tmp_path: Path) -> None:
    from trainer.export import export_random_checkpoint

    int8 = export_random_checkpoint(tmp_path / "int8.onnx", "tiny", weights="int8")
    with pytest.raises(UnsupportedGraph, match="MatMulNBits"):
        to_standard(onnx.load(str(int8)))
