"""The Zenoh side of the server: the inference queryable, batching workers, telemetry, liveliness.

Flow: the queryable callback (a Zenoh thread) does no decoding; it reads the payload bytes, stamps
the arrival time and hands the query to a bounded queue; a full queue is answered OVERLOADED at once
(load shedding). Worker threads take one query, gather whatever else arrives within `max_wait_ms`
(up to `max_batch`), decode and validate each, and run the valid ones as one ORT call on the model
that was active when the batch started (so a checkpoint swap never splits a batch, and in-flight
batches finish on the old engine). Each query is answered once and then dropped (finalized).

Error replies: a request that gets no actions is answered with `query.reply_err(encode(ErrorReply))`,
so a robot sees `reply.ok is None` and decodes `reply.err.payload` as an `ErrorReply` whose `code`
is a stable `ErrorCode`. Successful replies are `query.reply(key, encode(InferenceReply))`.

Replicas: the queryable is declared `complete=True` on `<prefix>/policy/infer/*`. With the default
`QueryTarget.BEST_MATCHING` (zenoh-python 1.10 has no `ANY`), Zenoh then delivers each query to one
complete queryable, so N replicas on one network answer each request exactly once; with
`complete=False` every replica would answer (measured: 2 replies per get with two replicas).
Robots also `get` with `consolidation=ConsolidationMode.NONE` so nothing is merged away (robot_client/
inference_client.py is the one client that does).

An OVERLOADED reply is sent from the Zenoh callback before any decoding, so its `seq` is None (the
robot matches it to its own `get`); every other error reply echoes `seq` once the request decoded.
Deadlines are compared with this host's wall clock (`deadline_slack_ms` absorbs clock skew).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from protocol import (
    ErrorCode,
    ErrorReply,
    Goal,
    InferenceReply,
    InferenceRequest,
    KeySpace,
    ProtocolError,
)
from protocol.codec import MAX_PAYLOAD_BYTES, MAX_STRING, decode, encode
from protocol.messages import CheckpointInfo, Telemetry
from server.checkpoints import ActiveModel, CheckpointRegistry
from server.engine import NoiseSource
from server.fleet import Fleet
from server.metrics import ServerMetrics

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ServiceConfig:
    """Batching and queueing knobs of the inference service."""

    server_id: str
    max_batch: int = 32
    max_wait_ms: float = 1.0
    queue_size: int = 256
    workers: int = 1
    seed: int = 0
    deadline_slack_ms: float = 0.0  # tolerated robot/server clock skew when checking deadlines

    def __post_init__(self) -> None:
        if not 1 <= self.max_batch <= 4096:
            raise ValueError(f"`max_batch` must be in [1, 4096]. Got {self.max_batch}.")
        if not 0.0 <= self.max_wait_ms <= 1000.0:
            raise ValueError(f"`max_wait_ms` must be in [0, 1000]. Got {self.max_wait_ms}.")
        if self.queue_size < 1:
            raise ValueError(f"`queue_size` must be >= 1. Got {self.queue_size}.")
        if not 1 <= self.workers <= 64:
            raise ValueError(f"`workers` must be in [1, 64]. Got {self.workers}.")


@dataclass
class _Pending:
    query: Any  # zenoh.Query, answered exactly once then dropped
    key: str
    payload: bytes
    arrived: float  # s, time.monotonic()
    arrived_wall: float  # s, time.time(): compared with the robot's sent_at and deadline
    answered: bool = False


@dataclass
class _Ready:
    item: _Pending
    request: InferenceRequest
    queue_ms: float


class InferenceService:
    """Serve inference queries on `keys.infer_all()` from the registry's active model."""

    def __init__(
        self,
        session: Any,
        keys: KeySpace,
        registry: CheckpointRegistry,
        config: ServiceConfig,
        metrics: ServerMetrics | None = None,
        fleet: Fleet | None = None,
    ) -> None:
        self.session = session
        self.keys = keys
        self.registry = registry
        self.config = config
        self.metrics = metrics or ServerMetrics()
        self.fleet = fleet or Fleet()
        self._noise = NoiseSource(config.seed)
        self._queue: queue.Queue[_Pending] = queue.Queue(maxsize=config.queue_size)
        self._stop = threading.Event()
        self._workers: list[threading.Thread] = []
        self._declared: list[Any] = []  # queryable, subscriber, token: undeclared in reverse
        self._queryable: Any = None
        self._started = False
        self._goal_lock = threading.Lock()

    # Life cycle ---------------------------------------------------------------------------

    def start(self) -> None:
        """Start workers, then declare the liveliness token, telemetry subscriber and queryable."""
        for i in range(self.config.workers):
            thread = threading.Thread(target=self._work, name=f"infer-worker-{i}", daemon=True)
            thread.start()
            self._workers.append(thread)
        self._declared.append(
            self.session.liveliness().declare_token(self.keys.server_alive(self.config.server_id))
        )
        # Robot entries exist only while a liveliness token does (history: tokens already out).
        self._declared.append(
            self.session.liveliness().declare_subscriber(
                self.keys.robots_alive(), self._on_robot_alive, history=True
            )
        )
        self._declared.append(
            self.session.declare_subscriber(self.keys.telemetry_all(), self._on_telemetry)
        )
        self._declared.append(
            self.session.declare_queryable(self.keys.checkpoint_info(), self._on_checkpoint_query)
        )
        self._queryable = self.session.declare_queryable(
            self.keys.infer_all(), self._on_query, complete=True
        )
        self._started = True
        logger.info(
            "server %s serving %s (max_batch=%d, max_wait_ms=%.2f, queue=%d, workers=%d)",
            self.config.server_id,
            self.keys.infer_all(),
            self.config.max_batch,
            self.config.max_wait_ms,
            self.config.queue_size,
            self.config.workers,
        )

    def stop(self, timeout: float = 5.0) -> None:
        """Stop taking queries, answer the ones queued, then undeclare everything."""
        if self._queryable is not None:
            self._queryable.undeclare()
            self._queryable = None
        self._stop.set()
        for thread in self._workers:
            thread.join(timeout)
        self._workers.clear()
        while self._declared:
            self._declared.pop().undeclare()
        self._started = False

    @property
    def zenoh_up(self) -> bool:
        return self._started and not self.session.is_closed()

    def queue_depth(self) -> int:
        return self._queue.qsize()

    # Control-surface helpers ----------------------------------------------------------------

    def publish_goal(self, robot_id: str, vx: float, yaw_rate: float, height: float) -> Goal:
        """Put a goal (next seq for that robot) on the robot's goal channel and remember it.
        Range checks are the caller's (the control surface knows the checkpoint's ranges)."""
        with self._goal_lock:
            goal = Goal(
                robot_id, vx, yaw_rate, height, self.fleet.next_goal_seq(robot_id), time.time()
            )
            self.session.put(self.keys.goal(robot_id), encode(goal))
            self.fleet.note_goal(goal)
        self.metrics.goals.inc()
        return goal

    # Zenoh callbacks (Zenoh threads: keep them short) ---------------------------------------

    def _on_query(self, query: Any) -> None:
        payload = query.payload
        size = 0 if payload is None else len(payload)
        # An oversized payload is refused here, before it is copied or queued: otherwise a burst
        # of them (zenoh accepts messages up to 1 GiB by default) would sit in the queue whole.
        too_large = size > MAX_PAYLOAD_BYTES
        item = _Pending(
            query,
            str(query.key_expr),
            b"" if payload is None or too_large else payload.to_bytes(),
            time.monotonic(),
            time.time(),
        )
        self.metrics.requests.inc()
        if too_large:
            self._reply_error(
                item,
                ErrorCode.PAYLOAD_TOO_LARGE,
                f"payload is {size} bytes; the limit is {MAX_PAYLOAD_BYTES}",
            )
            return
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self._reply_error(
                item, ErrorCode.OVERLOADED, f"queue full ({self.config.queue_size} waiting)"
            )
        else:
            self.metrics.queue_depth.set(self._queue.qsize())

    def _on_checkpoint_query(self, query: Any) -> None:
        """The active checkpoint's id and metadata: robots check goals against its ranges."""
        active = self.registry.active
        try:
            if active is None:
                error = ErrorReply(
                    ErrorCode.NO_MODEL.value, "no active checkpoint", self.config.server_id
                )
                query.reply_err(encode(error))
            else:
                info = CheckpointInfo(
                    active.name, active.checkpoint_id, 0, active.engine.metadata, active=True
                )
                query.reply(self.keys.checkpoint_info(), encode(info))
        except zenoh.ZError as exc:
            logger.debug("could not answer a checkpoint query: %s", exc)

    def _on_robot_alive(self, sample: Any) -> None:
        try:
            robot_id = self.keys.robot_id_from(str(sample.key_expr))
        except ProtocolError:
            return
        self.fleet.note_alive(robot_id, sample.kind == zenoh.SampleKind.PUT)
        self.metrics.robots_seen.set(self.fleet.count())

    def _on_telemetry(self, sample: Any) -> None:
        try:
            telemetry = decode(sample.payload.to_bytes(), Telemetry)
            if self.keys.robot_id_from(str(sample.key_expr)) != telemetry.robot_id:
                raise ProtocolError(
                    ErrorCode.BAD_ROBOT_ID, "telemetry robot_id differs from its key"
                )
        except ProtocolError as exc:
            logger.debug("dropping telemetry on %s: %s", sample.key_expr, exc)
            return
        self.metrics.telemetry.inc()
        self.fleet.note_telemetry(telemetry)
        self.metrics.robots_seen.set(self.fleet.count())

    # Workers ------------------------------------------------------------------------------

    def _next_batch(self) -> list[_Pending]:
        try:
            first = self._queue.get(timeout=0.05)
        except queue.Empty:
            return []
        batch = [first]
        until = time.monotonic() + self.config.max_wait_ms / 1e3
        while len(batch) < self.config.max_batch:
            remaining = until - time.monotonic()
            try:
                batch.append(
                    self._queue.get(timeout=remaining)
                    if remaining > 0
                    else self._queue.get_nowait()
                )
            except queue.Empty:
                break
        self.metrics.queue_depth.set(self._queue.qsize())
        return batch

    def _work(self) -> None:
        while not (self._stop.is_set() and self._queue.empty()):
            batch = self._next_batch()
            if not batch:
                continue
            try:
                self._process(batch)
            except Exception:  # a bug must not kill the worker; every query still gets an answer
                logger.exception("batch of %d failed", len(batch))
                for item in batch:
                    self._reply_error(item, ErrorCode.INTERNAL, "internal server error")

    def _process(self, batch: list[_Pending]) -> None:
        started = time.monotonic()
        now = time.time()
        active = self.registry.active  # read once: the whole batch runs on this model
        ready: list[_Ready] = []
        for item in batch:
            queue_ms = (started - item.arrived) * 1e3
            self.metrics.queue_seconds.observe(queue_ms / 1e3)
            try:
                request = decode(item.payload, InferenceRequest)
                if self.keys.robot_id_from(item.key) != request.robot_id:
                    raise ProtocolError(
                        ErrorCode.BAD_ROBOT_ID, "request robot_id differs from its key"
                    )
            except ProtocolError as exc:
                self._reply_error(item, exc.code, exc.message)
                continue
            if request.deadline + self.config.deadline_slack_ms / 1e3 < now:
                # Where the time went tells a robot's operator whether to look at the network
                # (transit: the robot's sent_at to this host's receipt, clock skew included) or
                # at this server (queue: receipt to the start of its batch).
                late_ms = (now - request.deadline) * 1e3
                transit_ms = (item.arrived_wall - request.sent_at) * 1e3
                self._reply_error(
                    item,
                    ErrorCode.DEADLINE_EXPIRED,
                    f"deadline passed {late_ms:.1f} ms ago (transit {transit_ms:.1f} ms, "
                    f"queued {queue_ms:.1f} ms)",
                    request,
                )
            elif active is None:
                self._reply_error(item, ErrorCode.NO_MODEL, "no active checkpoint", request)
            elif request.states.shape[0] != active.engine.history:
                self._reply_error(
                    item,
                    ErrorCode.MODEL_MISMATCH,
                    f"history {request.states.shape[0]} does not match the active checkpoint's "
                    f"h={active.engine.history} ({active.checkpoint_id})",
                    request,
                )
            else:
                ready.append(_Ready(item, request, queue_ms))
        if ready and active is not None:  # ready is empty when no model is active
            self._infer(active, ready)

    def _infer(self, active: ActiveModel, ready: list[_Ready]) -> None:
        engine = active.engine
        states = np.stack([r.request.states for r in ready])  # (B, h, 30)
        actions = np.stack([r.request.actions for r in ready])  # (B, h, 12)
        goals = np.stack([r.request.goals for r in ready])  # (B, h, 3)
        noise = np.stack(
            [self._noise.draw(r.request.robot_id, r.request.seq, engine.noise_shape) for r in ready]
        )  # (B,S,n,12)
        t0 = time.perf_counter()
        try:
            plans = engine.infer(states, actions, goals, noise)  # (B, n, 12)
        except Exception:  # ORT failures are ours, not the robot's: INTERNAL, logged with traceback
            logger.exception(
                "inference failed on %s for a batch of %d", active.checkpoint_id, len(ready)
            )
            for r in ready:
                self._reply_error(r.item, ErrorCode.INTERNAL, "inference failed", r.request)
            return
        infer_ms = (time.perf_counter() - t0) * 1e3
        self.metrics.infer_seconds.observe(infer_ms / 1e3)
        self.metrics.batch_size.observe(len(ready))
        for r, plan in zip(ready, plans, strict=True):
            reply = InferenceReply(
                robot_id=r.request.robot_id,
                seq=r.request.seq,
                tick=r.request.tick,
                actions=plan,
                checkpoint_id=active.checkpoint_id,
                server_id=self.config.server_id,
                queue_ms=r.queue_ms,
                infer_ms=infer_ms,
                batch_size=len(ready),
            )
            if self._answer(r.item, encode(reply), error=False):
                self.metrics.replies.inc()
            self.fleet.note_request(r.request.robot_id, r.queue_ms, infer_ms)

    # Replies ------------------------------------------------------------------------------

    def _answer(self, item: _Pending, payload: bytes, *, error: bool) -> bool:
        if item.answered:  # never twice, even after a failure half-way through a batch
            return False
        item.answered = True
        try:
            if error:
                item.query.reply_err(payload)
            else:
                item.query.reply(item.key, payload)
            return True
        except zenoh.ZError as exc:  # the querier went away or timed out: nothing left to do
            logger.debug("could not answer %s: %s", item.key, exc)
            return False
        finally:
            try:
                item.query.drop()
            except zenoh.ZError:
                logger.debug("query on %s was already finalized", item.key)

    def _reply_error(
        self, item: _Pending, code: ErrorCode, message: str, request: InferenceRequest | None = None
    ) -> None:
        if item.answered:
            return
        self.metrics.errors.labels(code=code.value).inc()
        robot_id = request.robot_id if request is not None else item.key.rsplit("/", 1)[-1][:128]
        reply = ErrorReply(
            code=code.value,
            message=message[:MAX_STRING],  # a longer one would not decode on the robot
            server_id=self.config.server_id,
            robot_id=robot_id,
            seq=None if request is None else request.seq,
        )
        self._answer(item, encode(reply), error=True)
