"""A checkpoint graph in default-domain ONNX only: ORT's contrib ops rewritten as standard ones.

Compilers other than ONNX Runtime (IREE's ONNX importer) know no `com.microsoft` domain, but the
product graph (`trainer.onnx_optimize`) uses four of its ops. Each is rewritten into the standard
ops that compute the same function, as ONNX Runtime's kernels define it:

- `Attention` (packed QKV projection, `unidirectional=1` = causal, scale 1/sqrt(head size));
- `MultiHeadAttention` with `past_key`/`past_value` (keys = past ++ new, no mask);
- `Gelu` (the exact erf form) and `FusedMatMul` with `transB` (Transpose + MatMul).

Anything else of that domain (`MatMulNBits` of the 8-bit form, `SkipLayerNormalization`, ...) raises
`UnsupportedGraph`. Torch-free: only `onnx` (the `iree` extra installs it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

MS_DOMAIN = "com.microsoft"
FORM_VERSION = 2  # bump when the rewrite changes: compiled caches key on it
MASKED_SCORE = -1e9  # exp underflows to exactly 0 in float32: masked keys get no weight, as in ORT


class UnsupportedGraph(ValueError):
    """The graph has an op this module cannot rewrite into standard ONNX."""


@dataclass
class _Rewriter:
    """Collects the replacement nodes and the constants they need."""

    graph: Any
    shapes: dict[str, tuple[int | None, ...]]  # tensor -> its dims, None where inference has none
    nodes: list[Any] = field(default_factory=list)
    inits: list[Any] = field(default_factory=list)
    count: int = 0

    def const(self, value: Any) -> str:
        from onnx import numpy_helper

        arr = np.asarray(value)
        arr = arr.astype(np.int64) if arr.dtype.kind in "iu" else arr.astype(np.float32)
        self.count += 1
        name = f"std_const_{self.count}"
        self.inits.append(numpy_helper.from_array(arr, name))
        return name

    def op(self, op_type: str, inputs: list[str], output: str | None = None, **attrs) -> str:
        from onnx import helper

        self.count += 1
        out = output or f"std_{op_type.lower()}_{self.count}"
        self.nodes.append(
            helper.make_node(op_type, inputs, [out], f"std_{op_type}_{self.count}", **attrs)
        )
        return out

    def heads(self, x: str, heads: int, head_size: int) -> str:
        """(B, S, H·dh) -> (B, H, S, dh)."""
        x = self.op("Reshape", [x, self.const([0, 0, heads, head_size])])
        return self.op("Transpose", [x], perm=[0, 2, 1, 3])

    def merge_heads(self, x: str, heads: int, head_size: int, output: str) -> str:
        """(B, H, S, dh) -> (B, S, H·dh)."""
        x = self.op("Transpose", [x], perm=[0, 2, 1, 3])
        return self.op("Reshape", [x, self.const([0, 0, heads * head_size])], output)

    def attend(self, q: str, k: str, v: str, scale: float, mask: str | None) -> str:
        """softmax(q k^T · scale [+ mask]) v over (B, H, ·, dh)."""
        s = self.op("MatMul", [q, self.op("Transpose", [k], perm=[0, 1, 3, 2])])
        s = self.op("Mul", [s, self.const(scale)])
        if mask is not None:
            s = self.op("Add", [s, mask])
        return self.op("MatMul", [self.op("Softmax", [s], axis=-1), v])


def _attrs(node) -> dict[str, Any]:
    from onnx import helper

    return {a.name: helper.get_attribute_value(a) for a in node.attribute}


def _width(graph, name: str) -> int:
    """The last dimension of an initializer (the packed QKV bias of `Attention`)."""
    for init in graph.initializer:
        if init.name == name:
            return int(init.dims[-1])
    raise UnsupportedGraph(f"`{name}` must be an initializer")


def _attention(rw: _Rewriter, node, attrs: dict[str, Any]) -> None:
    extra = [i for i in node.input[3:] if i]
    if extra or attrs.get("unidirectional", 0) != 1 or len(node.output) > 1 and node.output[1]:
        raise UnsupportedGraph(f"{node.name}: only causal `Attention` without mask or past")
    heads = int(attrs["num_heads"])
    head_size = _width(rw.graph, node.input[2]) // 3 // heads
    scale = float(attrs.get("scale", 0.0)) or head_size**-0.5
    qkv = rw.op("Add", [rw.op("MatMul", [node.input[0], node.input[1]]), node.input[2]])
    qkv = rw.op("Reshape", [qkv, rw.const([0, 0, 3 * heads, head_size])])
    qkv = rw.op("Transpose", [qkv], perm=[0, 2, 1, 3])  # (B, 3H, S, dh)
    q, k, v = (
        rw.op("Slice", [qkv, rw.const([i * heads]), rw.const([(i + 1) * heads]), rw.const([1])])
        for i in range(3)
    )
    # Causal: query i sees keys 0..i. A constant (S, S) mask, so every compiler sees its shape.
    length = _sequence_length(rw, node.input[0])
    if not length:
        raise UnsupportedGraph(f"{node.name}: `Attention` needs a static sequence length")
    mask = rw.const(np.triu(np.full((length, length), MASKED_SCORE, np.float32), k=1))
    rw.merge_heads(rw.attend(q, k, v, scale, mask), heads, head_size, node.output[0])


def _sequence_length(rw: _Rewriter, name: str) -> int | None:
    """Axis 1 of a (B, S, d) tensor: from shape inference, or from the constant target of the
    `Reshape` that made it (inference stops at the contrib ops, whose outputs it cannot type)."""
    if (known := rw.shapes.get(name, (None, None))[1]) is not None:
        return known
    from onnx import numpy_helper

    producer = next((n for n in rw.graph.node if name in n.output), None)
    inits = {i.name: i for i in rw.graph.initializer}
    if producer is None or producer.op_type != "Reshape" or producer.input[1] not in inits:
        return None
    target = numpy_helper.to_array(inits[producer.input[1]])
    return int(target[1]) if target.shape == (3,) and target[1] > 0 else None


def _multi_head_attention(rw: _Rewriter, node, attrs: dict[str, Any]) -> None:
    inputs = list(node.input) + [""] * (8 - len(node.input))
    if any(inputs[3:6]) or any(node.output[1:]) and _consumed(rw.graph, node.output[1:]):
        raise UnsupportedGraph(f"{node.name}: only `MultiHeadAttention` without bias or mask")
    heads = int(attrs["num_heads"])
    q_in, k_in, v_in, past_k, past_v = inputs[0], inputs[1], inputs[2], inputs[6], inputs[7]
    head_size = _head_size(rw, node, heads)
    scale = float(attrs.get("scale", 0.0)) or head_size**-0.5
    k, v = rw.heads(k_in, heads, head_size), rw.heads(v_in, heads, head_size)
    if past_k:
        k = rw.op("Concat", [past_k, k], axis=2)
        v = rw.op("Concat", [past_v, v], axis=2)
    out = rw.attend(rw.heads(q_in, heads, head_size), k, v, scale, None)
    rw.merge_heads(out, heads, head_size, node.output[0])


def _head_size(rw: _Rewriter, node, heads: int) -> int:
    """d / H from the query's inferred last dimension, or the past key's (already per head)."""
    for name, per_head in (
        (node.input[0], False),
        (node.input[6] if len(node.input) > 6 else "", True),
    ):
        last = rw.shapes.get(name, (None,))[-1]
        if last:
            return last if per_head else last // heads
    raise UnsupportedGraph(f"{node.name}: the head size cannot be inferred")


def _consumed(graph, names) -> bool:
    wanted = {n for n in names if n}
    used = {i for node in graph.node for i in node.input} | {o.name for o in graph.output}
    return bool(wanted & used)


def _gelu(rw: _Rewriter, node, attrs: dict[str, Any]) -> None:
    x = node.input[0]
    y = rw.op("Add", [rw.op("Erf", [rw.op("Div", [x, rw.const(np.sqrt(2.0))])]), rw.const(1.0)])
    rw.op("Mul", [rw.op("Mul", [x, y]), rw.const(0.5)], node.output[0])


def _fused_matmul(rw: _Rewriter, node, attrs: dict[str, Any]) -> None:
    if attrs.get("transB", 0) != 1 or any(
        attrs.get(k, d) != d for k, d in (("transA", 0), ("alpha", 1.0), ("transBatchA", 0))
    ):
        raise UnsupportedGraph(f"{node.name}: only `FusedMatMul` with transB=1")
    kt = rw.op("Transpose", [node.input[1]], perm=[0, 1, 3, 2])
    rw.op("MatMul", [node.input[0], kt], node.output[0])


def _shapes(model) -> dict[str, tuple[int | None, ...]]:
    from onnx import shape_inference

    inferred = shape_inference.infer_shapes(model, strict_mode=False, data_prop=True).graph
    return {
        info.name: tuple(d.dim_value if d.HasField("dim_value") else None for d in dims)
        for info in [*inferred.value_info, *inferred.input]
        if (dims := info.type.tensor_type.shape.dim)
    }


REWRITES = {
    "Attention": _attention,
    "MultiHeadAttention": _multi_head_attention,
    "Gelu": _gelu,
    "FusedMatMul": _fused_matmul,
}


def to_standard(model):
    """A copy of `model` (onnx.ModelProto) with every contrib op rewritten; default domain only."""
    import onnx

    out = onnx.ModelProto()
    out.CopyFrom(model)
    rw = _Rewriter(out.graph, _shapes(model))
    for node in model.graph.node:
        if node.domain != MS_DOMAIN:
            rw.nodes.append(node)
            continue
        rewrite = REWRITES.get(node.op_type)
        if rewrite is None:
            raise UnsupportedGraph(f"no standard form of {MS_DOMAIN} `{node.op_type}`")
        rewrite(rw, node, _attrs(node))
    del out.graph.node[:]
    out.graph.node.extend(rw.nodes)
    out.graph.initializer.extend(rw.inits)
    kept = [o for o in out.opset_import if o.domain != MS_DOMAIN]
    del out.opset_import[:]
    out.opset_import.extend(kept)
    onnx.checker.check_model(out)
    return out
