"""Static checks on a candidate checkpoint's bytes, before ONNX Runtime ever sees them.

ORT is handed the model as bytes, so a tensor stored as *external data* would be read from a path
relative to the server's working directory: a checkpoint could copy `.env` or a TLS key into its
output. A policy has no use for external data, local functions, subgraphs (If/Loop/Scan) or
exotic operators, so `check_model_bytes` refuses all of them. It walks the protobuf by hand
(`server.metadata`'s reader), so it needs neither `onnx` nor a session.
"""

from __future__ import annotations

from collections.abc import Iterator

from server.errors import CheckpointError
from server.metadata import iter_fields

# Operators a denoising transformer exports to (trainer's fused and traced graphs, and the usual
# elementwise/reduction/shape ops). No control flow, no random ops, no I/O-ish or sequence ops.
STANDARD_OPS = frozenset(
    [
        "Abs",
        "Add",
        "And",
        "ArgMax",
        "ArgMin",
        "BatchNormalization",
        "Cast",
        "CastLike",
        "Ceil",
        "Clip",
        "Concat",
        "Constant",
        "ConstantOfShape",
        "Cos",
        "CumSum",
        "Div",
        "Dropout",
        "DynamicQuantizeLinear",  # with MatMulInteger: `export --weights int8dyn`
        "Einsum",
        "Elu",
        "Equal",
        "Erf",
        "Exp",
        "Expand",
        "Flatten",
        "Floor",
        "Gather",
        "GatherElements",
        "GatherND",
        "Gelu",
        "Gemm",
        "Greater",
        "GreaterOrEqual",
        "HardSigmoid",
        "HardSwish",
        "Identity",
        "InstanceNormalization",
        "IsInf",
        "IsNaN",
        "LayerNormalization",
        "LeakyRelu",
        "Less",
        "LessOrEqual",
        "Log",
        "LogSoftmax",
        "MatMul",
        "MatMulInteger",
        "Max",
        "Mean",
        "Min",
        "Mish",
        "Mod",
        "Mul",
        "Neg",
        "Not",
        "Or",
        "Pow",
        "PRelu",
        "Range",
        "Reciprocal",
        "ReduceL2",
        "ReduceMax",
        "ReduceMean",
        "ReduceMin",
        "ReduceProd",
        "ReduceSum",
        "ReduceSumSquare",
        "Relu",
        "Reshape",
        "Round",
        "Selu",
        "Shape",
        "Sigmoid",
        "Sign",
        "Sin",
        "Size",
        "Slice",
        "Softmax",
        "Softplus",
        "Softsign",
        "Split",
        "Sqrt",
        "Squeeze",
        "Sub",
        "Sum",
        "Tanh",
        "Tile",
        "Transpose",
        "Trilu",
        "Unsqueeze",
        "Where",
        "Xor",
    ]
)
# ONNX Runtime's fused kernels that `trainer.onnx_optimize` / `onnx_quantize` write.
MICROSOFT_OPS = frozenset(
    [
        "Attention",
        "MultiHeadAttention",
        "Gelu",
        "FastGelu",
        "BiasGelu",
        "QuickGelu",
        "SkipLayerNormalization",
        "MatMulNBits",
    ]
)
ALLOWED_OPS: dict[str, frozenset[str]] = {
    "": STANDARD_OPS,
    "ai.onnx": STANDARD_OPS,
    "com.microsoft": MICROSOFT_OPS,
}

# Protobuf field numbers (onnx.proto3) of what the walk looks at.
_MODEL_GRAPH, _MODEL_TRAINING_INFO, _MODEL_FUNCTIONS = 7, 20, 25
_GRAPH_NODE, _GRAPH_INITIALIZER, _GRAPH_SPARSE_INITIALIZER = 1, 5, 15
_NODE_OP_TYPE, _NODE_ATTRIBUTE, _NODE_DOMAIN = 4, 5, 7
_ATTR_NAME, _ATTR_T, _ATTR_G, _ATTR_TENSORS, _ATTR_GRAPHS = 1, 5, 6, 10, 11
_ATTR_SPARSE_TENSOR, _ATTR_SPARSE_TENSORS = 22, 23
_TENSOR_NAME, _TENSOR_EXTERNAL_DATA, _TENSOR_DATA_LOCATION = 8, 13, 14
_SPARSE_VALUES, _SPARSE_INDICES = 1, 2
_DATA_LOCATION_EXTERNAL = 1


def _messages(data: bytes, number: int) -> Iterator[bytes]:
    for n, wire, value in iter_fields(data):
        if n == number and wire == 2:
            yield value


def _check_tensor(tensor: bytes, where: str) -> None:
    name = b""
    for n, wire, value in iter_fields(tensor):
        if n == _TENSOR_NAME and wire == 2:
            name = value
        external = (n == _TENSOR_EXTERNAL_DATA and wire == 2) or (
            n == _TENSOR_DATA_LOCATION and wire == 0 and value == _DATA_LOCATION_EXTERNAL
        )
        if external:
            shown = name.decode(errors="replace")[:60]
            raise CheckpointError(
                f"{where} tensor {shown!r} stores its data outside the file (external data); "
                "checkpoints must be self-contained"
            )


def _check_sparse(sparse: bytes, where: str) -> None:
    for part in (_SPARSE_VALUES, _SPARSE_INDICES):
        for tensor in _messages(sparse, part):
            _check_tensor(tensor, where)


def _check_node(node: bytes) -> str:
    op_type = domain = ""
    for n, wire, value in iter_fields(node):
        if wire != 2:
            continue
        if n == _NODE_OP_TYPE:
            op_type = value.decode(errors="replace")
        elif n == _NODE_DOMAIN:
            domain = value.decode(errors="replace")
        elif n == _NODE_ATTRIBUTE:
            _check_attribute(value, op_type or "?")
    allowed = ALLOWED_OPS.get(domain)
    if allowed is None or op_type not in allowed:
        label = f"{domain}::{op_type}" if domain else op_type
        raise CheckpointError(f"operator {label[:80]!r} is not on the server's allow-list")
    return op_type


def _check_attribute(attribute: bytes, op_type: str) -> None:
    for n, wire, value in iter_fields(attribute):
        if wire != 2:
            continue
        if n in (_ATTR_G, _ATTR_GRAPHS):
            raise CheckpointError(f"operator {op_type!r} carries a subgraph; none are allowed")
        if n in (_ATTR_T, _ATTR_TENSORS):
            _check_tensor(value, f"{op_type} attribute")
        elif n in (_ATTR_SPARSE_TENSOR, _ATTR_SPARSE_TENSORS):
            _check_sparse(value, f"{op_type} attribute")


def check_model_bytes(data: bytes) -> frozenset[str]:
    """Refuse external data, functions, training info, subgraphs and operators off the allow-list.
    Returns the operator types used. Raises CheckpointError naming the first offence."""
    graphs = 0
    ops: set[str] = set()
    for n, wire, value in iter_fields(data):
        if wire != 2:
            continue
        if n == _MODEL_FUNCTIONS:
            raise CheckpointError("model-local functions are not allowed in a checkpoint")
        if n == _MODEL_TRAINING_INFO:
            raise CheckpointError("training_info is not allowed in a checkpoint")
        if n != _MODEL_GRAPH:
            continue
        graphs += 1
        for gn, gwire, gvalue in iter_fields(value):
            if gwire != 2:
                continue
            if gn == _GRAPH_NODE:
                ops.add(_check_node(gvalue))
            elif gn == _GRAPH_INITIALIZER:
                _check_tensor(gvalue, "initializer")
            elif gn == _GRAPH_SPARSE_INITIALIZER:
                _check_sparse(gvalue, "sparse initializer")
    if graphs != 1:
        raise CheckpointError(f"not an ONNX model: {graphs} graphs")
    return frozenset(ops)
