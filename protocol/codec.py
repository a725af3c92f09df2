"""msgpack codec with validation on every decode. Never pickle.

Wire form of every message: a msgpack map with `kind`, `version` and the dataclass's fields. Arrays
travel as `{"dtype": "<f4", "shape": [...], "data": <bytes>}` (float32 little-endian, C order).
`decode` checks size, version, kind, required and unknown keys, types, dtype, shapes against the
protocol's spaces, finiteness and id charset; any failure raises `ProtocolError` and nothing else.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import msgpack
import numpy as np

from protocol.errors import ErrorCode, ProtocolError
from protocol.go1 import GOAL_SANITY_LIMITS
from protocol.keys import validate_id
from protocol.messages import (
    MESSAGE_TYPES,
    CheckpointInfo,
    ErrorReply,
    Goal,
    InferenceReply,
    InferenceRequest,
    RobotMode,
    RobotState,
    Telemetry,
)
from protocol.spaces import ACTION_DIM, GAIT_LABELS, GOAL_DIM, GOAL_FIELDS, NUM_JOINTS, STATE_DIM
from protocol.version import PROTOCOL_VERSION

MAX_PAYLOAD_BYTES = 64 * 1024  # a request with h=8 is ~1.5 KB; this leaves room for h up to 64
MAX_HISTORY = 64  # longest history / horizon any message may carry
MAX_STRING = 1024
WIRE_DTYPE = "<f4"
SUPPORTED_VERSIONS = frozenset({PROTOCOL_VERSION})

T = TypeVar("T")


# Field specifications -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Int:
    lo: int = 0
    hi: int = 2**63 - 1


@dataclass(frozen=True)
class _Float:
    lo: float = -math.inf
    hi: float = math.inf


@dataclass(frozen=True)
class _Str:
    max_len: int = MAX_STRING
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Id:
    pass


@dataclass(frozen=True)
class _Bool:
    pass


@dataclass(frozen=True)
class _Array:
    # Each entry is a fixed size or a symbolic name that must agree across the message.
    shape: tuple[int | str, ...]


@dataclass(frozen=True)
class _Bools:
    length: int


@dataclass(frozen=True)
class _Counts:
    pass


@dataclass(frozen=True)
class _Map:
    pass


@dataclass(frozen=True)
class _Optional:
    inner: Any


_TIME = _Float(0.0, 1e11)
_MS = _Float(-1.0, 1e7)
_SCHEMAS: dict[type, dict[str, Any]] = {
    InferenceRequest: {
        "robot_id": _Id(),
        "seq": _Int(),
        "tick": _Int(),
        "sent_at": _TIME,
        "deadline": _TIME,
        "states": _Array(("h", STATE_DIM)),
        "actions": _Array(("h", ACTION_DIM)),
        "goals": _Array(("h", GOAL_DIM)),
    },
    InferenceReply: {
        "robot_id": _Id(),
        "seq": _Int(),
        "tick": _Int(),
        "actions": _Array(("n", ACTION_DIM)),
        "checkpoint_id": _Str(128),
        "server_id": _Id(),
        "queue_ms": _MS,
        "infer_ms": _MS,
        "batch_size": _Int(1, 4096),
    },
    ErrorReply: {
        "code": _Str(64, tuple(c.value for c in ErrorCode)),
        "message": _Str(),
        "server_id": _Id(),
        "robot_id": _Optional(_Str(MAX_STRING)),  # may echo an invalid id, so not _Id
        "seq": _Optional(_Int()),
    },
    Goal: {
        "robot_id": _Id(),
        # the wire's hard goal limits, one per goal field (a checkpoint's own ranges are narrower)
        **{name: _Float(*GOAL_SANITY_LIMITS[name]) for name in GOAL_FIELDS},
        "seq": _Int(),
        "issued_at": _TIME,
    },
    RobotState: {
        "robot_id": _Id(),
        "episode": _Int(),
        "tick": _Int(),
        "time": _TIME,
        "state": _Array((STATE_DIM,)),
        "action": _Array((ACTION_DIM,)),
        "goal": _Array((GOAL_DIM,)),
    },
    Telemetry: {
        "robot_id": _Id(),
        "tick": _Int(),
        "time": _TIME,
        "base_lin_vel": _Array((3,)),
        "base_ang_vel": _Array((3,)),
        "goal": _Array((GOAL_DIM,)),
        "contacts": _Bools(4),
        "mode": _Str(32, tuple(m.value for m in RobotMode)),
        "latency_ms": _MS,
        "deadline_misses": _Int(),
        "mode_changes": _Counts(),
        "checkpoint_id": _Str(128),
        "fallen": _Bool(),
        "base_pos": _Array((3,)),
        "base_quat": _Array((4,)),
        "joint_pos": _Array((NUM_JOINTS,)),
        "gait": _Str(16, ("",) + GAIT_LABELS),
    },
    CheckpointInfo: {
        "name": _Str(255),
        "checkpoint_id": _Str(128),
        "size_bytes": _Int(),
        "metadata": _Map(),
        "active": _Bool(),
    },
}
_BY_KIND: dict[str, type] = {cls.KIND: cls for cls in MESSAGE_TYPES}


# Encoding -------------------------------------------------------------------------------------


def _encode_array(value: np.ndarray) -> dict[str, Any]:
    arr = np.ascontiguousarray(value, dtype=WIRE_DTYPE)
    return {"dtype": WIRE_DTYPE, "shape": list(arr.shape), "data": arr.tobytes()}


def encode(message: Any) -> bytes:
    """Serialize one protocol message to msgpack bytes."""
    cls = type(message)
    schema = _SCHEMAS.get(cls)
    if schema is None:
        raise TypeError(f"not a protocol message: {cls.__name__}")
    body: dict[str, Any] = {"kind": cls.KIND, "version": message.version}
    for name, spec in schema.items():
        value = getattr(message, name)
        if isinstance(spec, _Array):
            body[name] = _encode_array(value)
        elif isinstance(spec, _Bools):
            body[name] = [bool(v) for v in value]
        else:
            body[name] = value
    return msgpack.packb(body, use_bin_type=True)


# Decoding -------------------------------------------------------------------------------------


def _fail(code: ErrorCode, message: str) -> ProtocolError:
    return ProtocolError(code, message)


def _check_array(name: str, raw: Any, spec: _Array, dims: dict[str, int]) -> np.ndarray:
    if not isinstance(raw, dict) or set(raw) != {"dtype", "shape", "data"}:
        raise _fail(ErrorCode.BAD_TYPE, f"`{name}` must be an array map with dtype, shape, data")
    if raw["dtype"] != WIRE_DTYPE:
        raise _fail(
            ErrorCode.BAD_DTYPE, f"`{name}` dtype must be {WIRE_DTYPE!r}. Got {raw['dtype']!r:.40}"
        )
    shape = raw["shape"]
    if (
        not isinstance(shape, list)
        or len(shape) != len(spec.shape)
        or not all(isinstance(s, int) and not isinstance(s, bool) for s in shape)
    ):
        raise _fail(ErrorCode.BAD_SHAPE, f"`{name}` shape must have {len(spec.shape)} integer dims")
    for axis, (got, want) in enumerate(zip(shape, spec.shape, strict=True)):
        if isinstance(want, str):
            if not 1 <= got <= MAX_HISTORY:
                raise _fail(
                    ErrorCode.BAD_SHAPE,
                    f"`{name}` axis {axis} must be in 1..{MAX_HISTORY}. Got {got}",
                )
            if dims.setdefault(want, got) != got:
                raise _fail(
                    ErrorCode.BAD_SHAPE,
                    f"`{name}` axis {axis} is {got}, other arrays say {dims[want]}",
                )
        elif got != want:
            raise _fail(ErrorCode.BAD_SHAPE, f"`{name}` axis {axis} must be {want}. Got {got}")
    data = raw["data"]
    if not isinstance(data, bytes) or len(data) != 4 * math.prod(shape):
        raise _fail(ErrorCode.BAD_SHAPE, f"`{name}` data must be {4 * math.prod(shape)} bytes")
    arr = np.frombuffer(data, dtype=WIRE_DTYPE).reshape(shape).astype(np.float32)
    if not np.all(np.isfinite(arr)):
        raise _fail(ErrorCode.NOT_FINITE, f"`{name}` contains NaN or Inf")
    return arr


def _check_field(name: str, raw: Any, spec: Any, dims: dict[str, int]) -> Any:
    if isinstance(spec, _Optional):
        return None if raw is None else _check_field(name, raw, spec.inner, dims)
    if isinstance(spec, _Array):
        return _check_array(name, raw, spec, dims)
    if isinstance(spec, _Int):
        if not isinstance(raw, int) or isinstance(raw, bool):
            raise _fail(
                ErrorCode.BAD_TYPE, f"`{name}` must be an integer. Got {type(raw).__name__}"
            )
        if not spec.lo <= raw <= spec.hi:
            raise _fail(
                ErrorCode.OUT_OF_RANGE, f"`{name}` must be in [{spec.lo}, {spec.hi}]. Got {raw}"
            )
        return raw
    if isinstance(spec, _Float):
        if not isinstance(raw, int | float) or isinstance(raw, bool):
            raise _fail(ErrorCode.BAD_TYPE, f"`{name}` must be a number. Got {type(raw).__name__}")
        value = float(raw)
        if not math.isfinite(value):
            raise _fail(ErrorCode.NOT_FINITE, f"`{name}` must be finite. Got {value}")
        if not spec.lo <= value <= spec.hi:
            raise _fail(
                ErrorCode.OUT_OF_RANGE, f"`{name}` must be in [{spec.lo}, {spec.hi}]. Got {value}"
            )
        return value
    if isinstance(spec, _Str):
        if not isinstance(raw, str):
            raise _fail(ErrorCode.BAD_TYPE, f"`{name}` must be a string. Got {type(raw).__name__}")
        if len(raw) > spec.max_len:
            raise _fail(ErrorCode.OUT_OF_RANGE, f"`{name}` longer than {spec.max_len} characters")
        if spec.choices and raw not in spec.choices:
            raise _fail(
                ErrorCode.OUT_OF_RANGE,
                f"`{name}` must be one of {list(spec.choices)}. Got {raw!r:.40}",
            )
        return raw
    if isinstance(spec, _Id):
        return validate_id(raw, name)
    if isinstance(spec, _Bool):
        if not isinstance(raw, bool):
            raise _fail(ErrorCode.BAD_TYPE, f"`{name}` must be a boolean. Got {type(raw).__name__}")
        return raw
    if isinstance(spec, _Bools):
        if (
            not isinstance(raw, list)
            or len(raw) != spec.length
            or not all(isinstance(v, bool) for v in raw)
        ):
            raise _fail(ErrorCode.BAD_TYPE, f"`{name}` must be {spec.length} booleans")
        return list(raw)
    if isinstance(spec, _Counts):
        ok = isinstance(raw, dict) and all(
            isinstance(k, str)
            and len(k) <= 64
            and isinstance(v, int)
            and not isinstance(v, bool)
            and v >= 0
            for k, v in raw.items()
        )
        if not ok or len(raw) > 32:
            raise _fail(ErrorCode.BAD_TYPE, f"`{name}` must map up to 32 names to counts")
        return dict(raw)
    if isinstance(spec, _Map):
        if not isinstance(raw, dict) or not all(isinstance(k, str) for k in raw):
            raise _fail(ErrorCode.BAD_TYPE, f"`{name}` must be a map with string keys")
        return raw
    raise TypeError(f"unknown field spec {spec!r}")  # a bug in this module, not bad input


def decode_any(data: bytes | bytearray | memoryview, max_bytes: int = MAX_PAYLOAD_BYTES) -> Any:
    """Decode and validate one message of any kind. Raises ProtocolError only."""
    try:
        size = len(data)
        payload = bytes(data)
    except TypeError as exc:
        raise _fail(
            ErrorCode.MALFORMED, f"payload must be bytes. Got {type(data).__name__}"
        ) from exc
    if size > max_bytes:
        raise _fail(
            ErrorCode.PAYLOAD_TOO_LARGE, f"payload is {size} bytes; the limit is {max_bytes}"
        )
    try:
        body = msgpack.unpackb(payload, raw=False, use_list=True, strict_map_key=True)
    except Exception as exc:  # msgpack raises many types for garbage; all mean the same to us
        raise _fail(ErrorCode.MALFORMED, f"not valid msgpack: {type(exc).__name__}") from exc
    if not isinstance(body, dict):
        raise _fail(ErrorCode.MALFORMED, f"top level must be a map. Got {type(body).__name__}")
    version = body.get("version")
    if (
        not isinstance(version, int)
        or isinstance(version, bool)
        or version not in SUPPORTED_VERSIONS
    ):
        raise _fail(
            ErrorCode.UNSUPPORTED_VERSION,
            f"protocol version {version!r:.20} not supported; this side speaks {sorted(SUPPORTED_VERSIONS)}",
        )
    kind = body.get("kind")
    cls = _BY_KIND.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise _fail(ErrorCode.WRONG_KIND, f"unknown message kind {kind!r:.40}")
    schema = _SCHEMAS[cls]
    unknown = set(body) - set(schema) - {"kind", "version"}
    if unknown:
        # Names are the sender's: cut them short, or the error reply would outgrow MAX_STRING.
        names = [name[:40] for name in sorted(map(str, unknown))[:5]]
        raise _fail(ErrorCode.UNKNOWN_FIELD, f"unknown fields {names}")
    dims: dict[str, int] = {}
    values: dict[str, Any] = {"version": version}
    for name, spec in schema.items():
        if name not in body:
            if isinstance(spec, _Optional) or name in _DEFAULTED[cls]:
                continue
            raise _fail(ErrorCode.MISSING_FIELD, f"`{name}` is required in {cls.KIND}")
        values[name] = _check_field(name, body[name], spec, dims)
    return cls(**values)


def decode(
    data: bytes | bytearray | memoryview, expect: type[T], max_bytes: int = MAX_PAYLOAD_BYTES
) -> T:
    """Decode a message that must be of type `expect`. Raises ProtocolError only."""
    message = decode_any(data, max_bytes=max_bytes)
    if not isinstance(message, expect):
        raise _fail(ErrorCode.WRONG_KIND, f"expected {expect.KIND}, got {type(message).KIND}")  # type: ignore[attr-defined]
    return message


def _defaulted(cls: type) -> frozenset[str]:
    return frozenset(
        f.name
        for f in fields(cls)
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
    )


_DEFAULTED: dict[type, frozenset[str]] = {cls: _defaulted(cls) for cls in MESSAGE_TYPES}
