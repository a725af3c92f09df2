"""The wire contract shared by every side: spaces, key expressions, messages, codec, sessions."""

from protocol.codec import MAX_PAYLOAD_BYTES, decode, decode_any, encode
from protocol.errors import ErrorCode, ProtocolError
from protocol.keys import KeySpace, validate_id
from protocol.messages import (
    CheckpointInfo,
    ErrorReply,
    Goal,
    InferenceReply,
    InferenceRequest,
    RobotMode,
    RobotState,
    Telemetry,
)
from protocol.version import PACKAGE_VERSION, PROTOCOL_VERSION

__all__ = [
    "MAX_PAYLOAD_BYTES",
    "PACKAGE_VERSION",
    "PROTOCOL_VERSION",
    "CheckpointInfo",
    "ErrorCode",
    "ErrorReply",
    "Goal",
    "InferenceReply",
    "InferenceRequest",
    "KeySpace",
    "ProtocolError",
    "RobotMode",
    "RobotState",
    "Telemetry",
    "decode",
    "decode_any",
    "encode",
    "validate_id",
]
