"""The one exception the protocol raises, and its stable error codes.

Every decode failure raises `ProtocolError`; nothing else escapes a decoder. Codes are part of the
wire contract: error replies carry them, clients and metrics key on them. Never renumber or rename.
"""

from __future__ import annotations

from enum import StrEnum


class ErrorCode(StrEnum):
    """Stable error codes carried by error replies and raised by decoders."""

    MALFORMED = "malformed"  # not msgpack, or not a map at the top level
    PAYLOAD_TOO_LARGE = "payload_too_large"
    UNSUPPORTED_VERSION = "unsupported_version"
    WRONG_KIND = "wrong_kind"  # a valid message of another type
    MISSING_FIELD = "missing_field"
    UNKNOWN_FIELD = "unknown_field"
    BAD_TYPE = "bad_type"
    BAD_DTYPE = "bad_dtype"
    BAD_SHAPE = "bad_shape"
    NOT_FINITE = "not_finite"
    OUT_OF_RANGE = "out_of_range"
    BAD_ROBOT_ID = "bad_robot_id"
    # Server-side conditions (not decode failures), sent in error replies.
    DEADLINE_EXPIRED = "deadline_expired"
    OVERLOADED = "overloaded"
    NO_MODEL = "no_model"
    MODEL_MISMATCH = "model_mismatch"
    INTERNAL = "internal"


class ProtocolError(ValueError):
    """A message that breaks the wire contract. `code` is an `ErrorCode`, `message` says what and why."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(f"[{code.value}] {message}")
        self.code = ErrorCode(code)
        self.message = message
