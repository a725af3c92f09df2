"""Robot-side inference queries in tests, through the one `InferenceClient`, with each answer as
the protocol message it carries so tests can assert on it.

    replies = ask(session, keys, make_request("r1", history=4))   # [InferenceReply | ErrorReply]
    replies = query(session, raw_key, b"\\xc1garbage")             # any key, any payload
    pending = [send(session, key, payload) for ...]; answers(p.results())   # several in flight

An answer that is no protocol message (a contract break, or Zenoh's own error such as a timeout)
appears as the string `"<outcome>:<code>"`, e.g. `"transport:transport"` or `"error:malformed"`.
"""

from __future__ import annotations

from typing import Any

from protocol import ErrorReply, InferenceReply, InferenceRequest, KeySpace
from robot_client.inference_client import InferenceClient, InferenceResult, PendingQuery

Answer = InferenceReply | ErrorReply | str


def answers(results: list[InferenceResult]) -> list[Answer]:
    """Each classified answer as its protocol message, or `"<outcome>:<code>"` when it has none."""
    return [r.reply or r.error or f"{r.outcome.value}:{r.code}" for r in results]


def ask(
    session: Any, keys: KeySpace, request: InferenceRequest, timeout: float = 3.0
) -> list[Answer]:
    """One blocking query on the request's own robot key."""
    return answers(InferenceClient(session, keys, request.robot_id).query(request, timeout))


def query(session: Any, key: str, payload: bytes, timeout: float = 3.0) -> list[Answer]:
    """One blocking query of raw bytes on any key (including keys no robot id produces)."""
    return answers(InferenceClient.on_key(session, key).query(payload, timeout))


def send(session: Any, key: str, payload: bytes, timeout: float = 3.0) -> PendingQuery:
    """Start one query of raw bytes on any key; `answers(pending.results())` collects it."""
    return InferenceClient.on_key(session, key).start(payload, timeout)
