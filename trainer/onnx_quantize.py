"""8-bit weights for the fused graph: the per-step matrices as ONNX Runtime `MatMulNBits`.

At batch 1 a denoising step multiplies 4 rows by every weight matrix of the decoder, so a step is
bound by how fast the weights stream from cache; 8-bit weights quarter that traffic. Activations
are quantized per block of 32 on the fly (`accuracy_level` 4, int8 dot products).

Only matrices applied at every denoising step are quantized. The condition encoders and the
memory key/value projection run once per call, so 8 bits would save nothing there; and their
first layers carry the observation normalizer folded into their columns (scales from ~0.1 to
~10 side by side in one block), which block quantization would wreck (measured: > 1 rad of action
error when they were included, 0.01 rad without).

`quantize_dynamic_int8` is the other 8-bit form ONNX Runtime has, activations *and* weights in
8 bits: each per-step MatMul becomes `DynamicQuantizeLinear` + `MatMulInteger` (fused by ORT into
`DynamicQuantizeMatMul`: u8 activations quantized per tensor at run time, s8 weights, MLAS's
QGEMM, on AMX where the CPU has it), optionally `Attention` → `QAttention`; `export --weights
int8dyn` writes it with per-channel weights. Measured for issue 15 (bench/int8_probe.py, docs/results.md
"8-bit activations and weights"): 0.567 against fp32's 0.598 ms per robot at batch 32 on the
shipped DDPM, 1.51 against 1.11 ms at batch 1, and it fails the closed-loop rule — the GEMMs are
a quarter of a batch-32 call (the attention kernels half), and the per-tensor quantize of each
activation costs about half of what the AMX QGEMM saves. Not shipped.
"""

from __future__ import annotations

import copy
import logging
from typing import Any

# Weight initializer prefixes of the run-once parts (see onnx_optimize._Builder.memory/memory_kv).
ONCE_PER_CALL_WEIGHTS = ("io_w", "goal_w", "mem_kv_w")
BLOCK_SIZE = 32
DYNAMIC_WEIGHT_TYPES = ("s8", "u8")


def gemm_to_matmul(model: Any) -> Any:
    """A copy with every plain Gemm(x, W, b) as MatMul + Add, which the quantizer can see."""
    from onnx import helper

    model = copy.deepcopy(model)
    nodes = []
    for node in model.graph.node:
        if node.op_type == "Gemm" and len(node.input) == 3 and not node.attribute:
            mid = node.output[0] + "_mm"
            nodes.append(helper.make_node("MatMul", node.input[:2], [mid], name=node.name))
            nodes.append(helper.make_node("Add", [mid, node.input[2]], list(node.output)))
        else:
            nodes.append(node)
    del model.graph.node[:]
    model.graph.node.extend(nodes)
    return model


def run_once_matmuls(model: Any) -> list[str]:
    """Names of the MatMul nodes whose weight belongs to a run-once part."""
    return [
        node.name
        for node in model.graph.node
        if node.op_type == "MatMul"
        and len(node.input) == 2
        and node.input[1].startswith(ONCE_PER_CALL_WEIGHTS)
    ]


def _named(model: Any) -> Any:
    """`model` (modified) with every node named: the quantizers address nodes by name."""
    for i, node in enumerate(model.graph.node):
        if not node.name:
            node.name = f"{node.op_type}_q{i}"
    return model


def quantize_dynamic_int8(
    model: Any,
    *,
    per_channel: bool = False,
    reduce_range: bool = False,
    weight_type: str = "s8",
    attention: bool = False,
) -> Any:
    """The fused `model` with its per-step MatMuls dynamically quantized (a new model).

    8-bit activations (u8, per tensor, quantized at run time) times 8-bit weights (`weight_type`
    "s8" or "u8"; per output column with `per_channel`; 7-bit with `reduce_range`); `attention`
    also turns the self-attention `Attention` nodes into `QAttention`. The run-once matrices stay
    float32, as in `quantize_weights`.
    """
    import os
    import tempfile

    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    if weight_type not in DYNAMIC_WEIGHT_TYPES:
        raise ValueError(
            f"`weight_type` must be one of {DYNAMIC_WEIGHT_TYPES}. Got {weight_type!r}."
        )
    model = _named(gemm_to_matmul(model))
    quiet = logging.getLogger()  # quantize_dynamic warns through the root logger
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    fd, out = tempfile.mkstemp(suffix=".onnx")
    os.close(fd)
    try:
        quantize_dynamic(
            model,
            out,
            op_types_to_quantize=["MatMul", "Attention"] if attention else ["MatMul"],
            per_channel=per_channel,
            reduce_range=reduce_range,
            weight_type=QuantType.QInt8 if weight_type == "s8" else QuantType.QUInt8,
            nodes_to_exclude=run_once_matmuls(model),
            # Contrib-op outputs have no inferred type: the quantizer needs it told.
            extra_options={"MatMulConstBOnly": True, "DefaultTensorType": onnx.TensorProto.FLOAT},
        )
        return onnx.load(out)
    finally:
        quiet.setLevel(level)
        os.unlink(out)


def quantize_weights(model: Any, bits: int = 8) -> Any:
    """The fused `model` with its per-step weight matrices in `bits`-bit blocks (a new model)."""
    from onnxruntime.quantization.matmul_nbits_quantizer import (
        DefaultWeightOnlyQuantConfig,
        MatMulNBitsQuantizer,
    )

    if bits not in (4, 8):
        raise ValueError(f"`bits` must be 4 or 8. Got {bits!r}.")
    model = _named(gemm_to_matmul(model))
    config = DefaultWeightOnlyQuantConfig(
        block_size=BLOCK_SIZE, is_symmetric=True, accuracy_level=4, bits=bits
    )
    quiet = logging.getLogger("onnxruntime")
    level = quiet.level
    quiet.setLevel(logging.WARNING)  # the quantizer logs every node at INFO
    try:
        quant = MatMulNBitsQuantizer(
            model, algo_config=config, nodes_to_exclude=run_once_matmuls(model)
        )
        quant.process()
    finally:
        quiet.setLevel(level)
    return quant.model.model
