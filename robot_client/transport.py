"""The robot's side of the wire: inference queries, state/telemetry publishers, the goal subscriber.

Zenoh runs callbacks on its own threads; they only decode and hand the result to a thread-safe slot
(`ReplyInbox`, `GoalGate`) that the control loop reads. Replies count only from a trusted server
(`ServerTrust`); goals only in sequence and inside the active checkpoint's ranges (`GoalGate`),
which the robot asks the server for (`<prefix>/policy/checkpoint`) whenever a trusted reply names
a checkpoint it has no ranges for. Reconnection is Zenoh's: a peer or client
session with `connect` endpoints keeps retrying them, so the loop never has to notice an outage
(it just gets no replies and falls back). Only the first open of a client-mode session fails while
no router is up; `open_with_retry` keeps trying until it succeeds or the caller gives up.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from protocol.codec import decode, decode_any, encode
from protocol.errors import ErrorCode, ProtocolError
from protocol.keys import KeySpace
from protocol.messages import (
    CheckpointInfo,
    ErrorReply,
    Goal,
    InferenceReply,
    InferenceRequest,
    RobotState,
    Telemetry,
)
from protocol.session import ZenohConfig
from robot_client.goal_gate import GoalGate, parse_goal_ranges
from robot_client.server_trust import ServerTrust

logger = logging.getLogger(__name__)

TRANSPORT_ERROR = "transport"  # pseudo error code: the query failed below the protocol
UNTRUSTED = (
    "untrusted_server"  # pseudo error code: an answer from a server the robot does not trust
)


@dataclass(frozen=True)
class Received:
    """One answer to the request `request_seq`: a reply, an error reply, or an undecodable payload."""

    request_seq: int
    received_at: float  # time.monotonic()
    reply: InferenceReply | None = None
    error: ErrorReply | None = None
    error_code: str = ""  # the error reply's code, a decode failure's code, or TRANSPORT_ERROR


class ReplyInbox:
    """Thread-safe hand-off of replies from Zenoh threads to the loop thread."""

    def __init__(self, remember: int = 256) -> None:
        self._cond = threading.Condition()
        self._items: list[Received] = []
        self._finished: set[int] = set()
        self._finished_order: deque[int] = deque()
        self._remember = remember

    def put(self, item: Received) -> None:
        with self._cond:
            self._items.append(item)
            self._cond.notify_all()

    def finish(self, request_seq: int) -> None:
        """The query `request_seq` is over (all replies in, or timed out)."""
        with self._cond:
            self._finished.add(request_seq)
            self._finished_order.append(request_seq)
            while len(self._finished_order) > self._remember:
                self._finished.discard(self._finished_order.popleft())
            self._cond.notify_all()

    def drain(self) -> list[Received]:
        with self._cond:
            items, self._items = self._items, []
            return items

    def wait_for(self, request_seq: int, timeout: float) -> bool:
        """Block until an answer to `request_seq` is queued or its query ended; False on timeout."""

        def ready() -> bool:
            return request_seq in self._finished or any(
                i.request_seq == request_seq for i in self._items
            )

        with self._cond:
            return self._cond.wait_for(ready, timeout=timeout)


def open_with_retry(
    config: ZenohConfig,
    stop: threading.Event | None = None,
    first_delay: float = 0.25,
    max_delay: float = 4.0,
    max_wait: float | None = None,
) -> Any:
    """`zenoh.open`, retried with back-off (a client session fails while its router is down)."""
    import zenoh

    delay = first_delay
    started = time.monotonic()
    while True:
        try:
            return zenoh.open(config.to_zenoh())
        except zenoh.ZError as exc:
            waited = time.monotonic() - started
            if (stop is not None and stop.is_set()) or (
                max_wait is not None and waited >= max_wait
            ):
                raise
            logger.warning("zenoh open failed (%s); retrying in %.2f s", exc, delay)
            if stop is not None:
                stop.wait(delay)
            else:
                time.sleep(delay)
            delay = min(max_delay, delay * 2.0)


class ZenohTransport:
    """One robot's Zenoh endpoints. Use as a context manager or call `close()`."""

    def __init__(
        self,
        config: ZenohConfig,
        keys: KeySpace,
        robot_id: str,
        session: Any = None,
        stop: threading.Event | None = None,
        trusted_servers: tuple[str, ...] = (),
    ) -> None:
        import zenoh

        self._zenoh = zenoh
        self.keys = keys
        self.robot_id = robot_id
        self.inbox = ReplyInbox()
        self.goals = GoalGate()
        self.trust = ServerTrust(trusted_servers)
        self.untrusted_replies = 0
        self._ask_lock = threading.Lock()
        self._asking = False  # a checkpoint-info query is in flight
        self.send_failures = 0
        self._owns_session = session is None
        self.session = session if session is not None else open_with_retry(config, stop)
        s = self.session
        self._trust_sub = None if self.trust.configured else self.trust.follow(s, keys)
        self._state_pub = s.declare_publisher(keys.state(robot_id))
        self._telemetry_pub = s.declare_publisher(keys.telemetry(robot_id))
        self._goal_sub = s.declare_subscriber(keys.goal(robot_id), self._on_goal)
        self._token = s.liveliness().declare_token(keys.robot_alive(robot_id))
        self._infer_key = keys.infer(robot_id)
        # Declared only for its matching status: is any policy queryable reachable right now?
        self._querier = s.declare_querier(self._infer_key, target=zenoh.QueryTarget.BEST_MATCHING)
        self._closed = False
        self._ask_ranges()

    def policy_available(self) -> bool:
        """Whether a queryable for this robot's inference key is reachable now."""
        return bool(self._querier.matching_status.matching)

    def wait_for_policy(self, timeout: float, stop: threading.Event | None = None) -> bool:
        """Block until `policy_available()` (True) or `timeout` s pass (False)."""
        deadline = time.monotonic() + timeout
        while not self.policy_available():
            if time.monotonic() >= deadline or (stop is not None and stop.is_set()):
                return False
            time.sleep(0.01)
        return True

    # ----------------------------------------------------------------- requests
    def request(self, req: InferenceRequest, timeout: float) -> bool:
        """Send one inference query; answers go to `inbox`. False if Zenoh refused to send it."""
        seq = req.seq
        zenoh = self._zenoh
        handler = zenoh.handlers.Callback(
            lambda reply: self._on_reply(seq, reply), lambda: self.inbox.finish(seq)
        )
        try:
            self.session.get(
                self._infer_key,
                handler,
                payload=encode(req),
                target=zenoh.QueryTarget.BEST_MATCHING,
                # Every reply as soon as it arrives: the plan buffer drops duplicates itself.
                consolidation=zenoh.ConsolidationMode.NONE,
                timeout=timeout,
            )
        except zenoh.ZError:
            self.send_failures += 1
            logger.warning("inference query seq %d not sent", seq, exc_info=True)
            self.inbox.finish(seq)
            return False
        return True

    def _on_reply(self, seq: int, reply: Any) -> None:
        now = time.monotonic()
        if reply.ok is not None:
            payload = reply.ok.payload.to_bytes()
        else:
            payload = reply.err.payload.to_bytes()
        try:
            message = decode_any(payload)
        except ProtocolError as exc:
            if reply.ok is None:  # Zenoh's own error (e.g. the query timed out): not a server reply
                text = payload[:80].decode("utf-8", "replace")
                logger.debug("query seq %d ended with a transport error: %s", seq, text)
                self.inbox.put(Received(seq, now, error_code=TRANSPORT_ERROR))
            else:
                logger.warning("undecodable reply to seq %d: %s", seq, exc)
                self.inbox.put(Received(seq, now, error_code=exc.code.value))
            return
        server_id = getattr(message, "server_id", None)
        if isinstance(server_id, str) and not self.trust.trusts(server_id):
            self.untrusted_replies += 1
            logger.warning("ignoring a reply to seq %d from untrusted server %r", seq, server_id)
            self.inbox.put(Received(seq, now, error_code=UNTRUSTED))
            return
        if isinstance(message, InferenceReply):
            self.inbox.put(Received(seq, now, reply=message))
            if message.checkpoint_id != self.goals.ranges_for:
                self._ask_ranges(expected=message.checkpoint_id)
        elif isinstance(message, ErrorReply):
            self.inbox.put(Received(seq, now, error=message, error_code=message.code))
        else:
            self.inbox.put(Received(seq, now, error_code=ErrorCode.WRONG_KIND.value))

    # ----------------------------------------------------------------- goals
    def _on_goal(self, sample: Any) -> None:
        try:
            goal = decode(sample.payload.to_bytes(), expect=Goal)
        except ProtocolError as exc:
            self.goals.reject(f"bad goal on {sample.key_expr}: {exc}")
            return
        if goal.robot_id != self.robot_id:
            self.goals.reject(f"goal for {goal.robot_id!r} arrived on {self.robot_id!r}'s channel")
            return
        self.goals.offer(goal)
        if self.goals.ranges is None:
            self._ask_ranges()  # the goal waits for them

    def _ask_ranges(self, expected: str | None = None) -> None:
        """Ask the server for the active checkpoint's goal ranges (non-blocking, one query in
        flight). `expected`: the checkpoint id a trusted reply named; an answer for another
        checkpoint is ignored (the next reply asks again)."""
        with self._ask_lock:
            if self._asking:
                return
            self._asking = True
        zenoh = self._zenoh

        def done() -> None:
            with self._ask_lock:
                self._asking = False

        try:
            self.session.get(
                self.keys.checkpoint_info(),
                zenoh.handlers.Callback(lambda r: self._on_checkpoint_info(expected, r), done),
                target=zenoh.QueryTarget.BEST_MATCHING,
                timeout=5.0,
            )
        except zenoh.ZError:
            logger.warning("could not ask for the active checkpoint's ranges", exc_info=True)
            done()

    def _on_checkpoint_info(self, expected: str | None, reply: Any) -> None:
        if reply.ok is None:
            return
        try:
            info = decode(reply.ok.payload.to_bytes(), expect=CheckpointInfo)
        except ProtocolError as exc:
            logger.warning("bad checkpoint info: %s", exc)
            return
        ranges = parse_goal_ranges(info.metadata)
        if ranges is None or (expected is not None and info.checkpoint_id != expected):
            logger.warning("checkpoint info for %s does not fit", info.checkpoint_id)
            return
        self.goals.set_ranges(info.checkpoint_id, ranges)

    # ----------------------------------------------------------------- publications
    def publish_state(self, message: RobotState) -> None:
        self._put(self._state_pub, message)

    def publish_telemetry(self, message: Telemetry) -> None:
        self._put(self._telemetry_pub, message)

    def _put(self, publisher: Any, message: Any) -> None:
        try:
            publisher.put(encode(message))
        except self._zenoh.ZError:
            self.send_failures += 1
            logger.warning("publication on %s failed", publisher.key_expr, exc_info=True)

    # ----------------------------------------------------------------- lifetime
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for entity in (
            *([self._trust_sub] if self._trust_sub is not None else []),
            self._token,
            self._querier,
            self._goal_sub,
            self._state_pub,
            self._telemetry_pub,
        ):
            entity.undeclare()
        if self._owns_session:
            self.session.close()

    def __enter__(self) -> ZenohTransport:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
