"""Checkpoint metadata: read it from ONNX bytes without onnx/onnxruntime, and validate it.

The document's keys and checks are `protocol.checkpoint_metadata.CheckpointMetadata`'s (the same type
the exporter writes); this module only finds the JSON in the model and turns its errors into
CheckpointError.

The JSON document lives in the model's `metadata_props` under `protocol.spaces.ONNX_METADATA_KEY`
(docs/architecture.md §6). `read_metadata_props` walks the top level of the ModelProto by hand (a few dozen
lines of protobuf wire format), so listing a directory of checkpoints never builds a session.
"""

from __future__ import annotations

from protocol import spaces
from protocol.checkpoint_metadata import CheckpointMetadata, CheckpointMetadataError
from server.errors import CheckpointError

_METADATA_PROPS_FIELD = 14  # ModelProto.metadata_props (repeated StringStringEntryProto)


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        if pos >= len(data) or shift > 63:
            raise CheckpointError("not an ONNX model: truncated protobuf varint")
        byte = data[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return result, pos
        shift += 7


def iter_fields(data: bytes):
    """Yield (field_number, wire_type, value) for one protobuf message; bytes for wire type 2."""
    pos = 0
    while pos < len(data):
        tag, pos = _varint(data, pos)
        number, wire = tag >> 3, tag & 7
        if wire == 0:
            value, pos = _varint(data, pos)
        elif wire == 1:
            value, pos = data[pos : pos + 8], pos + 8
        elif wire == 2:
            length, pos = _varint(data, pos)
            value, pos = data[pos : pos + length], pos + length
        elif wire == 5:
            value, pos = data[pos : pos + 4], pos + 4
        else:
            raise CheckpointError(f"not an ONNX model: protobuf wire type {wire}")
        if pos > len(data) or number == 0:
            raise CheckpointError("not an ONNX model: truncated protobuf message")
        yield number, wire, value


def read_metadata_props(data: bytes) -> dict[str, str]:
    """The model's metadata_props as a dict. Raises CheckpointError on bytes that are not ONNX."""
    props: dict[str, str] = {}
    saw_graph = False
    for number, wire, value in iter_fields(data):
        saw_graph |= number == 7 and wire == 2
        if number != _METADATA_PROPS_FIELD or wire != 2:
            continue
        entry = {n: v for n, w, v in iter_fields(value) if w == 2}
        try:
            props[entry.get(1, b"").decode()] = entry.get(2, b"").decode()
        except UnicodeDecodeError as exc:
            raise CheckpointError("metadata_props entry is not UTF-8") from exc
    if not saw_graph:
        raise CheckpointError("not an ONNX model: no graph")
    return props


def parse_metadata(props: dict[str, str]) -> CheckpointMetadata:
    """The checkpoint's metadata, validated by its one type. Raises CheckpointError naming the bad key."""
    raw = props.get(spaces.ONNX_METADATA_KEY)
    if raw is None:
        raise CheckpointError(
            f"no `{spaces.ONNX_METADATA_KEY}` entry in the model's metadata_props"
        )
    try:
        return CheckpointMetadata.from_json(raw)
    except CheckpointMetadataError as exc:
        raise CheckpointError(str(exc)) from exc
