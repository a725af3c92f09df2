"""The robot's side of the wire: inference queries, state/telemetry publishers, the goal subscriber.

Inference queries go through the one `InferenceClient` (`robot_client/inference_client.py`), which
classifies each answer; this module adds what only the robot loop needs: the inbox, server trust,
the goal ranges and the active checkpoint's history length.

Zenoh runs callbacks on its own threads; they only decode and hand the result to a thread-safe slot
(`ReplyInbox`, `GoalGate`) that the control loop reads. Replies count only from a trusted server
(`ServerTrust`); goals only in sequence and inside the active checkpoint's ranges (`GoalGate`).
The robot asks the server for the active checkpoint's info (`<prefix>/policy/checkpoint`) whenever
a trusted reply names a checkpoint it has no ranges for, or a `MODEL_MISMATCH` error says its
requests carry the wrong history length (after an unusable answer, not again for
INFO_MIN_INTERVAL_S); the info gives the goal ranges and the checkpoint's h (`CheckpointHistory`),
which the loop then sends. Reconnection is Zenoh's: a peer or client
session with `connect` endpoints keeps retrying them, so the loop never has to notice an outage
(it just gets no replies and falls back). Only the first open of a client-mode session fails while
no router is up; `open_with_retry` keeps trying until it succeeds or the caller gives up.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from protocol.codec import decode, encode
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
from robot_client.checkpoint_history import CheckpointHistory
from robot_client.goal_gate import GoalGate, parse_goal_ranges
from robot_client.inference_client import (
    TRANSPORT_CODE,
    InferenceClient,
    InferenceResult,
    Outcome,
)
from robot_client.server_trust import ServerTrust

logger = logging.getLogger(__name__)

TRANSPORT_ERROR = TRANSPORT_CODE  # pseudo error code: the query failed below the protocol
UNTRUSTED = (
    "untrusted_server"  # pseudo error code: an answer from a server the robot does not trust
)
# After an info answer the robot cannot use (a bad h, bad ranges), no new info query for this long:
# otherwise every 50 Hz MODEL_MISMATCH error of every robot would ask again. Each trigger recurs on
# the next reply, so a skipped one is not lost; a usable answer (a normal swap) sets no backoff.
INFO_MIN_INTERVAL_S = 0.5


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
        self.checkpoint_history = CheckpointHistory()
        self.trust = ServerTrust(trusted_servers)
        self.untrusted_replies = 0
        self._ask_lock = threading.Lock()
        self._asking = False  # a checkpoint-info query is in flight
        self._quiet_until = -math.inf  # no info query before this monotonic time (backoff)
        self.send_failures = 0
        self._owns_session = session is None
        self.session = session if session is not None else open_with_retry(config, stop)
        s = self.session
        self._trust_sub = None if self.trust.configured else self.trust.follow(s, keys)
        self._state_pub = s.declare_publisher(keys.state(robot_id))
        self._telemetry_pub = s.declare_publisher(keys.telemetry(robot_id))
        self._goal_sub = s.declare_subscriber(keys.goal(robot_id), self._on_goal)
        self._token = s.liveliness().declare_token(keys.robot_alive(robot_id))
        self.client = InferenceClient(s, keys, robot_id)
        self._closed = False
        self._ask_checkpoint_info()

    def wait_for_policy(self, timeout: float, stop: threading.Event | None = None) -> bool:
        """Block until a policy queryable for this robot is reachable (True) or `timeout` s pass."""
        return self.client.wait_until_reachable(timeout, stop)

    # ----------------------------------------------------------------- requests
    def request(self, req: InferenceRequest, timeout: float) -> bool:
        """Send one inference query; answers go to `inbox`. False if Zenoh refused to send it."""
        seq = req.seq
        sent = self.client.send(
            req,
            timeout,
            on_result=lambda result: self._on_result(seq, result),
            on_done=lambda: self.inbox.finish(seq),
        )
        if not sent:
            self.send_failures += 1
        return sent

    def _on_result(self, seq: int, result: InferenceResult) -> None:
        at = result.received_at
        if result.outcome is Outcome.TRANSPORT:
            logger.debug("query seq %d ended with a transport error: %s", seq, result.message)
            self.inbox.put(Received(seq, at, error_code=TRANSPORT_ERROR))
            return
        server_id = result.server_id
        if server_id is not None and not self.trust.trusts(server_id):
            self.untrusted_replies += 1
            logger.warning("ignoring a reply to seq %d from untrusted server %r", seq, server_id)
            self.inbox.put(Received(seq, at, error_code=UNTRUSTED))
            return
        if result.reply is not None:
            self.inbox.put(Received(seq, at, reply=result.reply))
            if result.reply.checkpoint_id != self.goals.ranges_for:
                self._ask_checkpoint_info(expected=result.reply.checkpoint_id)
            return
        if result.error is None:  # an answer that breaks the wire contract
            logger.warning("undecodable reply to seq %d: %s", seq, result.describe())
        elif result.code == ErrorCode.MODEL_MISMATCH:  # the active checkpoint wants another h
            self._ask_checkpoint_info()
        self.inbox.put(Received(seq, at, error=result.error, error_code=result.code))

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
            self._ask_checkpoint_info()  # the goal waits for the ranges

    def _ask_checkpoint_info(self, expected: str | None = None) -> None:
        """Ask the server for the active checkpoint's info: goal ranges and h (non-blocking, one
        query in flight; for INFO_MIN_INTERVAL_S after an unusable answer, none). `expected`: the
        checkpoint id a trusted reply named; an answer for another checkpoint is ignored (the next
        reply asks again)."""
        with self._ask_lock:
            if self._asking or time.monotonic() < self._quiet_until:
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
            logger.warning("could not ask for the active checkpoint's info", exc_info=True)
            done()

    def _on_checkpoint_info(self, expected: str | None, reply: Any) -> None:
        if reply.ok is None:
            return
        try:
            info = decode(reply.ok.payload.to_bytes(), expect=CheckpointInfo)
        except ProtocolError as exc:
            logger.warning("bad checkpoint info: %s", exc)
            self._back_off()
            return
        if expected is not None and info.checkpoint_id != expected:
            logger.warning("checkpoint info for %s, expected %s", info.checkpoint_id, expected)
            return
        self.checkpoint_history.offer(info.checkpoint_id, info.metadata)
        active = self.checkpoint_history.get()
        if active is None or active.checkpoint_id != info.checkpoint_id:
            self._back_off()  # its h is unusable: asking again at once would get the same answer
        ranges = parse_goal_ranges(info.metadata)
        if ranges is None:
            logger.warning("checkpoint info for %s has no valid goal ranges", info.checkpoint_id)
            self._back_off()
            return
        self.goals.set_ranges(info.checkpoint_id, ranges)

    def _back_off(self) -> None:
        with self._ask_lock:
            self._quiet_until = time.monotonic() + INFO_MIN_INTERVAL_S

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
