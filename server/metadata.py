"""Checkpoint metadata: read it from ONNX bytes without onnx/onnxruntime, and validate it.

The JSON document lives in the model's `metadata_props` under `protocol.spaces.ONNX_METADATA_KEY`
(docs/architecture.md §6). `read_metadata_props` walks the top level of the ModelProto by hand (a few dozen
lines of protobuf wire format), so listing a directory of checkpoints never builds a session.
"""

from __future__ import annotations

import json
import math
from typing import Any

from protocol import spaces
from protocol.codec import MAX_HISTORY
from protocol.version import PROTOCOL_VERSION
from server.errors import CheckpointError

SAMPLERS = ("ddpm", "ddim", "none")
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


def parse_metadata(props: dict[str, str]) -> dict[str, Any]:
    """The checkpoint's JSON metadata, validated. Raises CheckpointError naming the bad key."""
    raw = props.get(spaces.ONNX_METADATA_KEY)
    if raw is None:
        raise CheckpointError(
            f"no `{spaces.ONNX_METADATA_KEY}` entry in the model's metadata_props"
        )
    try:
        meta = json.loads(raw)
    except ValueError as exc:
        raise CheckpointError(f"metadata is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise CheckpointError("metadata must be a JSON object")
    validate_metadata(meta)
    return meta


def _int(meta: dict[str, Any], key: str, lo: int, hi: int) -> int:
    value = meta[key]
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise CheckpointError(
            f"metadata `{key}` must be an integer in [{lo}, {hi}]. Got {value!r:.40}."
        )
    return value


def _goal_ranges(meta: dict[str, Any]) -> dict[str, tuple[float, float]]:
    ranges = meta["goal_ranges"]
    if not isinstance(ranges, dict) or set(ranges) != set(spaces.GOAL_FIELDS):
        raise CheckpointError(
            f"metadata `goal_ranges` must have exactly {list(spaces.GOAL_FIELDS)}. Got {ranges!r:.80}."
        )
    out: dict[str, tuple[float, float]] = {}
    for name in spaces.GOAL_FIELDS:
        pair = ranges[name]
        ok = (
            isinstance(pair, list | tuple)
            and len(pair) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in pair)
            and all(math.isfinite(v) for v in pair)
        )
        if not ok or not pair[0] <= pair[1]:
            raise CheckpointError(
                f"metadata `goal_ranges.{name}` must be [lo, hi]. Got {pair!r:.40}."
            )
        sane_lo, sane_hi = spaces.GOAL_SANITY_LIMITS[name]
        if pair[0] < sane_lo or pair[1] > sane_hi:
            raise CheckpointError(
                f"metadata `goal_ranges.{name}` {list(pair)} exceeds the protocol limits "
                f"[{sane_lo}, {sane_hi}]."
            )
        out[name] = (float(pair[0]), float(pair[1]))
    return out


def validate_metadata(meta: dict[str, Any]) -> None:
    """Check every key the server relies on against the protocol's spaces."""
    missing = [k for k in spaces.CHECKPOINT_METADATA_KEYS if k not in meta]
    if missing:
        raise CheckpointError(f"metadata is missing keys {missing}")
    if meta["protocol_version"] != PROTOCOL_VERSION:
        raise CheckpointError(
            f"metadata `protocol_version` must be {PROTOCOL_VERSION}. Got {meta['protocol_version']!r:.20}."
        )
    for key, want in (
        ("state_dim", spaces.STATE_DIM),
        ("action_dim", spaces.ACTION_DIM),
        ("goal_dim", spaces.GOAL_DIM),
    ):
        if meta[key] != want:
            raise CheckpointError(f"metadata `{key}` must be {want}. Got {meta[key]!r:.20}.")
    _int(meta, "history", 1, MAX_HISTORY)
    _int(meta, "horizon", 1, MAX_HISTORY)
    _int(meta, "sampling_steps", 1, 10_000)
    if meta["sampler"] not in SAMPLERS:
        raise CheckpointError(
            f"metadata `sampler` must be one of {list(SAMPLERS)}. Got {meta['sampler']!r:.40}."
        )
    if meta["action_mode"] != spaces.ACTION_MODE:
        raise CheckpointError(
            f"metadata `action_mode` must be {spaces.ACTION_MODE!r}. Got {meta['action_mode']!r:.40}."
        )
    ranges = _goal_ranges(meta)
    default = meta["default_goal"]
    if not isinstance(default, dict) or set(default) != set(spaces.GOAL_FIELDS):
        raise CheckpointError(f"metadata `default_goal` must have {list(spaces.GOAL_FIELDS)}.")
    for name, (lo, hi) in ranges.items():
        value = default[name]
        if not isinstance(value, int | float) or isinstance(value, bool) or not lo <= value <= hi:
            raise CheckpointError(
                f"metadata `default_goal.{name}` must lie in goal_ranges [{lo}, {hi}]. Got {value!r:.20}."
            )


def goal_ranges(meta: dict[str, Any]) -> dict[str, tuple[float, float]]:
    """The validated goal ranges of a metadata document."""
    return _goal_ranges(meta)
