"""The one robot-side inference client: send an `InferenceRequest` as a Zenoh query and classify
each answer as a plan (OK), a server error (its code and message) or a transport failure.

    client = InferenceClient(session, KeySpace(), "go1-0")
    for result in client.query(request, timeout=0.1):       # blocking: every answer
        if result.ok: plan = result.reply.actions          # (n, 12) rad
    client.send(request, 0.1, on_result=inbox.put)          # non-blocking: answers on Zenoh threads

Every inference query of the project goes through `InferenceClient._get`: the robot loop
(`robot_client/transport.py`), remote evaluation (`robot_client/remote_policy.py`), the load
generator (`robot_client/request_stream.py`), bench/ and the tests. Its options are the server's
contract (`server/inference_service.py`): `QueryTarget.BEST_MATCHING` reaches one complete
queryable, so one replica answers; `ConsolidationMode.NONE` delivers every reply as it arrives
(the caller drops duplicates, as the plan buffer does). Replies are decoded with the protocol's
payload limit (`protocol.codec.MAX_PAYLOAD_BYTES`).

How a Zenoh reply is classified (`classify`):
- an `InferenceReply` -> OK;
- an `ErrorReply` (the server's `reply_err`) -> ERROR with the server's code and message;
- an OK-channel payload that does not decode, or decodes to another message -> ERROR with the
  decode failure's code (a server that breaks the wire contract);
- an error-channel payload that is no protocol message -> TRANSPORT: Zenoh's own error, such as
  `Timeout` when a queryable took the query and never answered.
A query that ends with no reply at all (no queryable matched) yields no result; `query` returns
an empty list and `send` only calls `on_done`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from protocol.codec import MAX_PAYLOAD_BYTES, decode_any, encode
from protocol.errors import ErrorCode, ProtocolError
from protocol.keys import KeySpace
from protocol.messages import ErrorReply, InferenceReply, InferenceRequest

logger = logging.getLogger(__name__)

TRANSPORT_CODE = (
    "transport"  # the `code` of a TRANSPORT result: the query failed below the protocol
)
_REASON_CHARS = 80  # of a Zenoh error text kept as the reason


class Outcome(StrEnum):
    """What one answer to an inference query was."""

    OK = "ok"  # a plan
    ERROR = "error"  # the server (or something posing as one) answered with an error code
    TRANSPORT = "transport"  # no protocol answer: Zenoh's own error (e.g. the query timed out)


@dataclass(frozen=True)
class InferenceResult:
    """One classified answer. OK: `reply`. ERROR: `code` and `message` (`error` when the server's
    `ErrorReply` decoded). TRANSPORT: `code` is TRANSPORT_CODE and `message` the reason."""

    outcome: Outcome
    received_at: float  # time.monotonic() when the answer arrived
    reply: InferenceReply | None = None
    error: ErrorReply | None = None
    code: str = ""
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.outcome is Outcome.OK

    @property
    def actions(self) -> np.ndarray:
        """The plan a[t : t+n], (n, 12) rad; ValueError for anything but an OK result."""
        if self.reply is None:
            raise ValueError(f"no actions in a {self.outcome.value} result: {self.describe()}")
        return self.reply.actions

    @property
    def server_id(self) -> str | None:
        """The server that signed the answer (None for transport failures and errors without one)."""
        message = self.reply if self.reply is not None else self.error
        server_id = getattr(message, "server_id", None)
        return server_id if isinstance(server_id, str) else None

    def describe(self) -> str:
        """One line for logs and exceptions."""
        if self.outcome is Outcome.OK:
            return f"ok: seq {self.reply.seq} from {self.reply.checkpoint_id}"  # type: ignore[union-attr]
        if self.outcome is Outcome.ERROR:
            return f"server error [{self.code}] {self.message}"
        return f"transport failure: {self.message}"


def classify(is_ok: bool, payload: bytes, received_at: float | None = None) -> InferenceResult:
    """One Zenoh reply (`reply.ok is not None`, its payload bytes) as an `InferenceResult`."""
    at = time.monotonic() if received_at is None else received_at
    try:
        message = decode_any(payload, max_bytes=MAX_PAYLOAD_BYTES)
    except ProtocolError as exc:
        if not is_ok:  # Zenoh's own error text, not a server's reply
            reason = payload[:_REASON_CHARS].decode("utf-8", "replace")
            return InferenceResult(Outcome.TRANSPORT, at, code=TRANSPORT_CODE, message=reason)
        return InferenceResult(Outcome.ERROR, at, code=exc.code.value, message=exc.message)
    if isinstance(message, InferenceReply) and is_ok:
        return InferenceResult(Outcome.OK, at, reply=message)
    if isinstance(message, ErrorReply):
        return InferenceResult(
            Outcome.ERROR, at, error=message, code=message.code, message=message.message
        )
    kind = type(message).__name__
    return InferenceResult(
        Outcome.ERROR,
        at,
        code=ErrorCode.WRONG_KIND.value,
        message=f"a {kind} on the {'reply' if is_ok else 'error'} channel of an inference query",
    )


def classify_reply(reply: Any) -> InferenceResult:
    """`classify` on a `zenoh.Reply`."""
    at = time.monotonic()
    if reply.ok is not None:
        return classify(True, reply.ok.payload.to_bytes(), at)
    return classify(False, reply.err.payload.to_bytes(), at)


class PendingQuery:
    """A query in flight (`InferenceClient.start`)."""

    def __init__(self, handler: Any) -> None:
        self._handler = handler

    def results(self) -> list[InferenceResult]:
        """Block until the query ends; every answer classified, in arrival order (`received_at`
        is when it was read here: use `InferenceClient.send` for arrival times)."""
        return [classify_reply(reply) for reply in self._handler]


class InferenceClient:
    """Inference queries for one robot id over an open Zenoh session (the caller owns the session)."""

    def __init__(self, session: Any, keys: KeySpace, robot_id: str) -> None:
        self._init(session, keys.infer(robot_id))

    @classmethod
    def on_key(cls, session: Any, key: str) -> InferenceClient:
        """A client for any key expression, unvalidated: for tests that attack the server with
        keys no robot id can produce (wildcards, another robot's key)."""
        client = cls.__new__(cls)
        client._init(session, key)
        return client

    def _init(self, session: Any, key: str) -> None:
        import zenoh

        self._zenoh = zenoh
        self.session = session
        self.key = key

    def _get(self, payload: InferenceRequest | bytes, timeout: float, handler: Any = None) -> Any:
        """The one Zenoh get of an inference query. `payload`: a request, or bytes already
        encoded (a load generator's pre-encoded requests, a fuzzer's malformed ones)."""
        zenoh = self._zenoh
        data = payload if isinstance(payload, bytes | bytearray) else encode(payload)
        return self.session.get(
            self.key,
            handler,
            payload=bytes(data),
            target=zenoh.QueryTarget.BEST_MATCHING,
            consolidation=zenoh.ConsolidationMode.NONE,
            timeout=timeout,
        )

    def query(self, payload: InferenceRequest | bytes, timeout: float) -> list[InferenceResult]:
        """Send one query and block until it ends (all replies in, or `timeout` s); every answer
        classified, in arrival order. Raises `zenoh.ZError` if Zenoh refuses to send it."""
        return self.start(payload, timeout).results()

    def start(self, payload: InferenceRequest | bytes, timeout: float) -> PendingQuery:
        """Send one query now and collect its answers later (several queries in flight from one
        thread). Raises `zenoh.ZError` if Zenoh refuses to send it."""
        return PendingQuery(self._get(payload, timeout))

    def send(
        self,
        payload: InferenceRequest | bytes,
        timeout: float,
        on_result: Callable[[InferenceResult], None],
        on_done: Callable[[], None] | None = None,
    ) -> bool:
        """Send one query without blocking. Each answer is classified and passed to `on_result` on
        a Zenoh thread (keep it short); `on_done` runs once the query is over. False (and
        `on_done` already called) if Zenoh refused to send it."""
        zenoh = self._zenoh
        done = on_done or (lambda: None)
        handler = zenoh.handlers.Callback(lambda reply: on_result(classify_reply(reply)), done)
        try:
            self._get(payload, timeout, handler)
        except zenoh.ZError:
            logger.warning("inference query on %s not sent", self.key, exc_info=True)
            done()
            return False
        return True

    def wait_until_reachable(self, timeout: float, stop: threading.Event | None = None) -> bool:
        """Block until a queryable for this key is reachable (True) or `timeout` s pass (False).
        Routes appear a moment after a session connects; a get before that finds nobody."""
        querier = self._declare_querier()
        try:
            deadline = time.monotonic() + timeout
            while not querier.matching_status.matching:
                if time.monotonic() >= deadline or (stop is not None and stop.is_set()):
                    return False
                time.sleep(0.01)
            return True
        finally:
            querier.undeclare()

    def _declare_querier(self) -> Any:
        # Declared only for its matching status (queries go through `_get`, whose timeout is
        # per call, which a querier's is not).
        return self.session.declare_querier(self.key, target=self._zenoh.QueryTarget.BEST_MATCHING)
