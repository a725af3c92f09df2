"""8-bit weights for the fused graph: the per-step matrices as ONNX Runtime `MatMulNBits`.

At batch 1 a denoising step multiplies 4 rows by every weight matrix of the decoder, so a step is
bound by how fast the weights stream from cache; 8-bit weights quarter that traffic. Activations
are quantized per block of 32 on the fly (`accuracy_level` 4, int8 dot products).

Only matrices applied at every denoising step are quantized. The condition encoders and the
memory key/value projection run once per call, so 8 bits would save nothing there; and their
first layers carry the observation normalizer folded into their columns (scales from ~0.1 to
~10 side by side in one block), which block quantization would wreck (measured: > 1 rad of action
error when they were included, 0.01 rad without).
"""

from __future__ import annotations

import copy
import logging
from typing import Any

# Weight initializer prefixes of the run-once parts (see onnx_optimize._Builder.memory/memory_kv).
ONCE_PER_CALL_WEIGHTS = ("io_w", "goal_w", "mem_kv_w")
BLOCK_SIZE = 32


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


def quantize_weights(model: Any, bits: int = 8) -> Any:
    """The fused `model` with its per-step weight matrices in `bits`-bit blocks (a new model)."""
    from onnxruntime.quantization.matmul_nbits_quantizer import (
        DefaultWeightOnlyQuantConfig,
        MatMulNBitsQuantizer,
    )

    if bits not in (4, 8):
        raise ValueError(f"`bits` must be 4 or 8. Got {bits!r}.")
    model = gemm_to_matmul(model)
    for i, node in enumerate(model.graph.node):  # the quantizer addresses nodes by name
        if not node.name:
            node.name = f"{node.op_type}_q{i}"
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
