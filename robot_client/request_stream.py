"""A robot-like stream of inference requests that measures itself: the load generator of
`scripts/soak.py` and of the reliability suite (tests/reliability), built on the one
`InferenceClient`.

    stream = RequestStream(session, KeySpace(), "good-0", rate_hz=50.0, history=8)
    stream.start(); ...; stats = stream.stop()     # StreamStats: sent, ok, misses, duplicates, ...

A stream sends one `InferenceRequest` per period without blocking on the reply, keeps every
classified answer per sequence number, and after `stop()` reports what a robot would care about:
requests with no answer, answers beyond the deadline (misses), answers that name another seq or
tick (mismatched), sequence numbers answered more than once (duplicates), error codes (a
transport failure counts under `transport`), and round-trip percentiles.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from protocol.codec import encode
from protocol.keys import KeySpace
from protocol.messages import InferenceRequest
from robot_client.inference_client import InferenceClient, InferenceResult

CONTROL_PERIOD_S = 0.02  # 50 Hz (docs/architecture.md §4)
SLOW_FRACTION = 0.5  # an OK reply slower than this share of its deadline is kept in `slow`
MAX_ERROR_MESSAGES = 10  # per stream and stats() call


def make_request(
    robot_id: str = "good-0",
    seq: int = 1,
    tick: int | None = None,
    history: int = 8,
    deadline_s: float = 5.0,
    seed: int | None = None,
) -> InferenceRequest:
    """A valid request (plausible proprioception near the stand pose)."""
    rng = np.random.default_rng(seq if seed is None else seed)
    now = time.time()
    states = rng.normal(0.0, 0.05, (history, 30)).astype(np.float32)  # (h, 30)
    states[:, 26] = -1.0  # projected gravity of a level base
    return InferenceRequest(
        robot_id=robot_id,
        seq=seq,
        tick=seq if tick is None else tick,
        sent_at=now,
        deadline=now + deadline_s,
        states=states,
        actions=rng.normal(0.0, 0.05, (history, 12)).astype(np.float32),  # (h, 12) rad
        goals=np.tile(np.array([0.3, 0.0, 0.27], np.float32), (history, 1)),  # (h, 3)
    )


def wait_for_server(
    session: Any, keys: KeySpace, history: int = 8, timeout: float = 30.0, robot_id: str = "warmup"
) -> None:
    """Right after connecting a get may find no route yet: retry until a plan comes back for a
    valid request with this `history` (as robot `robot_id`, whose noise draws this uses up)."""
    client = InferenceClient(session, keys, robot_id)
    request = encode(make_request(robot_id, history=history))
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(result.ok for result in client.query(request, 1.0)):
            return
        time.sleep(0.1)
    raise TimeoutError(f"no inference server answered within {timeout} s")


@dataclass
class _Sent:
    tick: int
    sent: float  # time.monotonic()
    deadline: float  # time.monotonic()
    answers: list[InferenceResult] = field(default_factory=list)
    finished: bool = False


@dataclass
class StreamStats:
    """What one stream saw. `misses` = requests without an OK reply by their deadline."""

    robot_id: str
    sent: int = 0
    ok: int = 0
    errors: dict[str, int] = field(default_factory=dict)
    no_answer: int = 0
    misses: int = 0
    late_ok: int = 0
    duplicates: int = 0
    mismatched: int = 0
    checkpoint_ids: list[str] = field(default_factory=list)  # in order of change
    latency_ms: dict[str, float] = field(default_factory=dict)  # OK replies only
    latencies: list[float] = field(default_factory=list, repr=False)
    # Where the time of slow OK replies went (round trip, server queue, server inference; ms) and
    # the first error messages: enough to tell a slow server from a slow network or generator.
    slow: list[tuple[float, float, float]] = field(default_factory=list, repr=False)
    error_messages: list[tuple[float, str]] = field(default_factory=list)  # (sent, message)

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("latencies")
        out.pop("slow")
        return out


def percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {}
    arr = np.asarray(values)
    out = {f"p{q}": round(float(np.percentile(arr, q)), 3) for q in (50, 90, 99)}
    out["max"] = round(float(arr.max()), 3)
    return out


def run_paced(
    period: float, stop: threading.Event, action: Any, max_lag: float | None = None
) -> None:
    """Call `action()` every `period` seconds until `stop` is set. After falling behind by more
    than `max_lag` (default five periods; a loaded machine) the schedule restarts from now instead
    of bursting to catch up."""
    max_lag = 5 * period if max_lag is None else max_lag
    next_at = time.monotonic()
    while not stop.is_set():
        action()
        next_at += period
        delay = next_at - time.monotonic()
        if delay > 0:
            stop.wait(delay)
        elif delay < -max_lag:
            next_at = time.monotonic()


class RequestStream:
    """A robot-like stream of valid requests at `rate_hz`, each due `deadline_s` after sending."""

    def __init__(
        self,
        session: Any,
        keys: KeySpace,
        robot_id: str,
        rate_hz: float = 50.0,
        history: int = 8,
        deadline_s: float = CONTROL_PERIOD_S,
        query_timeout_s: float = 1.0,
        first_seq: int = 1,
    ) -> None:
        self.robot_id = robot_id
        self.client = InferenceClient(session, keys, robot_id)
        self.period = 1.0 / rate_hz
        self.history = history
        self.deadline_s = deadline_s
        self.query_timeout_s = query_timeout_s
        self._seq = first_seq - 1
        self._sent: dict[int, _Sent] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # One template request, re-stamped per send: building arrays each period costs CPU that
        # a loaded 2-core CI machine does not have.
        self._template = make_request(robot_id, history=history)

    def start(self) -> RequestStream:
        self._thread = threading.Thread(target=self._run, name=f"stream-{self.robot_id}")
        self._thread.daemon = True
        self._thread.start()
        return self

    def send_one(self) -> int:
        """Send the next request now; returns its seq."""
        self._seq += 1
        seq = self._seq
        now_wall, now = time.time(), time.monotonic()
        req = self._template
        req.seq, req.tick, req.sent_at, req.deadline = (
            seq,
            seq,
            now_wall,
            now_wall + self.deadline_s,
        )
        record = _Sent(seq, now, now + self.deadline_s)
        with self._lock:
            self._sent[seq] = record
        self.client.send(
            req,
            self.query_timeout_s,
            on_result=lambda result: self._on_result(seq, result),
            on_done=lambda: self._on_finish(seq),
        )
        return seq

    def _run(self) -> None:
        run_paced(self.period, self._stop, self.send_one)

    def _on_result(self, seq: int, result: InferenceResult) -> None:
        with self._lock:
            record = self._sent.get(seq)
            if record is not None:
                record.answers.append(result)

    def _on_finish(self, seq: int) -> None:
        with self._lock:
            record = self._sent.get(seq)
            if record is not None:
                record.finished = True

    def stop(self, drain_s: float | None = None) -> StreamStats:
        """Stop sending, wait for open queries to end, and summarize."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        end = time.monotonic() + (self.query_timeout_s + 1.0 if drain_s is None else drain_s)
        while time.monotonic() < end:
            with self._lock:
                if all(s.finished for s in self._sent.values()):
                    break
            time.sleep(0.02)
        return self.stats()

    def stats(self, take_finished: bool = False) -> StreamStats:
        """Stats over every request so far; `take_finished` counts only the queries that have
        ended and forgets them (a long soak reads windows without keeping every record)."""
        stats = StreamStats(self.robot_id)
        errors: Counter[str] = Counter()
        with self._lock:
            if take_finished:
                records = sorted((s, r) for s, r in self._sent.items() if r.finished)
                for seq, _ in records:
                    del self._sent[seq]
            else:
                records = sorted(self._sent.items())
        for seq, rec in records:
            stats.sent += 1
            if not rec.answers:
                stats.no_answer += 1
            if len(rec.answers) > 1:
                stats.duplicates += 1
            got_ok_in_time = False
            for result in rec.answers:
                at = result.received_at
                if result.reply is not None:
                    message = result.reply
                    if message.seq != seq or message.tick != rec.tick:
                        stats.mismatched += 1
                        continue
                    stats.ok += 1
                    round_trip_ms = (at - rec.sent) * 1e3
                    stats.latencies.append(round_trip_ms)
                    if round_trip_ms > SLOW_FRACTION * self.deadline_s * 1e3:
                        stats.slow.append((round_trip_ms, message.queue_ms, message.infer_ms))
                    if at <= rec.deadline:
                        got_ok_in_time = True
                    else:
                        stats.late_ok += 1
                    if (
                        not stats.checkpoint_ids
                        or stats.checkpoint_ids[-1] != message.checkpoint_id
                    ):
                        stats.checkpoint_ids.append(message.checkpoint_id)
                    continue
                errors[result.code] += 1
                if result.error is not None:
                    if len(stats.error_messages) < MAX_ERROR_MESSAGES:
                        stats.error_messages.append((rec.sent, f"{result.code}: {result.message}"))
                    if result.error.seq not in (None, seq):
                        stats.mismatched += 1
            stats.misses += not got_ok_in_time
        stats.errors = dict(errors)
        stats.latency_ms = percentiles(stats.latencies)
        return stats
