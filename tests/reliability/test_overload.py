"""Overload: offered load far beyond capacity must be shed with explicit OVERLOADED replies from
the bounded queue, so the latency of the requests that are answered stays bounded (instead of a
queue that grows and takes everyone past their deadline).

Capacity is made small and known: max_batch 4, queue 16, and every batch made 15 ms slower (a
test-only wrapper on the engine object), so the server does at most ~4 requests per ~17 ms
(≈ 240/s) while 24 streams offer 100 Hz each (≈ 2400/s, in their own process).
"""

from __future__ import annotations

import time
from typing import Any

from protocol import ErrorReply, InferenceReply, KeySpace, encode
from robot_client.request_stream import make_request
from tests.support.queries import query
from tests.support.stream_process import StreamProcess

KEYS = KeySpace()
QUEUE, BATCH, EXTRA_S = 16, 4, 0.015
# Worst wait of an admitted request: the batch in progress, then QUEUE / BATCH batches ahead.
BOUND_MS = (QUEUE / BATCH + 1) * (EXTRA_S * 1e3 + 10.0)


def test_overload_is_shed_explicitly_with_bounded_latency(
    server_factory: Any, zenoh_endpoint: str, robot_session: Any, report: Any
) -> None:
    live = server_factory(queue_size=QUEUE, max_batch=BATCH, max_wait_ms=1.0)
    engine = live.context.registry.active.engine
    real_infer = engine.infer

    def slow_infer(*args: Any, **kwargs: Any) -> Any:
        time.sleep(EXTRA_S)
        return real_infer(*args, **kwargs)

    engine.infer = slow_infer  # instance attribute: this engine only, no hook in the product
    try:
        robots = ",".join(f"flood-{i}" for i in range(24))
        flood = StreamProcess(zenoh_endpoint, robots, rate_hz=100.0, deadline_ms=2000.0).start()
        time.sleep(2.0)
        # While the queue is full: an oversized payload is refused before it is queued (or
        # copied), so it gets PAYLOAD_TOO_LARGE, never OVERLOADED, and never waits.
        huge = [
            query(robot_session, KEYS.infer("huge"), b"\x00" * (1 << 20), 5.0) for _ in range(10)
        ]
        time.sleep(2.0)
        stats = flood.stop()
    finally:
        engine.infer = real_infer
    sent = sum(s["sent"] for s in stats)
    ok = sum(s["ok"] for s in stats)
    overloaded = sum(s["errors"].get("overloaded", 0) for s in stats)
    other_errors = {c: n for s in stats for c, n in s["errors"].items() if c != "overloaded"}
    p99_max = max(s["latency_ms"].get("p99", 0.0) for s in stats)
    summary = {
        "offered": sent,
        "offered_per_s": round(sent / 4.0),
        "answered_ok": ok,
        "overloaded": overloaded,
        "other_errors": other_errors,
        "no_answer": sum(s["no_answer"] for s in stats),
        "duplicates": sum(s["duplicates"] for s in stats),
        "worst_stream_p99_ms": p99_max,
        "bound_ms": BOUND_MS,
        "median_stream_p50_ms": sorted(s["latency_ms"].get("p50", 0.0) for s in stats)[
            len(stats) // 2
        ],
    }
    summary["huge_during_overload"] = sorted({r.code for rs in huge for r in rs})
    report.add("overload", **summary)
    assert all(len(rs) == 1 and isinstance(rs[0], ErrorReply) for rs in huge), huge
    assert summary["huge_during_overload"] == ["payload_too_large"], summary
    assert sent > 3 * 240 * 4, summary  # offered at least 3× capacity
    assert overloaded > 0.3 * sent, summary
    assert ok > 0 and summary["no_answer"] == 0 and summary["duplicates"] == 0, summary
    assert not other_errors, summary
    # p99 of what was answered stays near the queue's bound (4× slack: on a loaded 2-core box the
    # shedding itself competes for the GIL). Without shedding the queue would grow by ~2500/s and
    # answers would be seconds late by the end of the 4 s flood.
    assert p99_max < 4 * BOUND_MS, summary
    # And the server is fine right after: a normal request is answered at once.
    started = time.monotonic()
    replies = query(robot_session, KEYS.infer("after"), encode(make_request("after")), 5.0)
    assert len(replies) == 1 and isinstance(replies[0], InferenceReply)
    assert time.monotonic() - started < 0.5
