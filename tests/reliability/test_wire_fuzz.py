"""Bad input at the wire: fuzz the LIVE server's inference queryable over a real Zenoh session on
loopback while a well-behaved robot streams valid requests at 50 Hz beside it.

Every bad input must get exactly one answer, an `ErrorReply` with the expected code (never
INTERNAL, never silence, never two), and the server must stay up and keep serving the good stream,
most of it within its 20 ms deadline. Categories, counts and the good stream's misses go to the
reliability report.

Replays and out-of-order sequence numbers (documented behaviour): the server keeps no per-robot
sequence state, because requests are self-contained and any replica may answer any of them
(docs/architecture.md §5). A replayed or out-of-order request is therefore answered like any other: one reply
echoing *its* seq and tick, or DEADLINE_EXPIRED once its deadline has passed. Discarding replays
is the robot's job: its plan buffer drops a second reply for a seq (DUPLICATE) and any plan older
than the one in use (STALE), which the last test here shows on the same replies.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import msgpack
import numpy as np
import pytest
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol import ErrorCode, ErrorReply, Goal, InferenceReply, KeySpace, encode
from protocol.codec import MAX_PAYLOAD_BYTES
from protocol.messages import Telemetry
from protocol.session import ZenohConfig, open_session
from robot_client.inference_client import InferenceClient
from robot_client.plan_buffer import Plan, PlanBuffer, Verdict
from robot_client.request_stream import make_request, wait_for_server
from server.process import ServerProcess, free_port
from tests.support.queries import query
from tests.support.report import metric_value
from tests.support.servers import serve_process
from tests.support.stream_process import StreamProcess

KEYS = KeySpace()
FUZZ_ID = "fuzz-1"
H = 8  # the tiny checkpoint's history
DECODE_CODES = {
    c.value
    for c in ErrorCode
    if c
    not in (
        ErrorCode.INTERNAL,
        ErrorCode.OVERLOADED,
        ErrorCode.NO_MODEL,
        ErrorCode.DEADLINE_EXPIRED,
    )
}
ANY_BUT_INTERNAL = {c.value for c in ErrorCode} - {ErrorCode.INTERNAL.value}


def valid_map(robot_id: str = FUZZ_ID, seq: int = 7, history: int = H) -> dict[str, Any]:
    """A valid request as the msgpack map it travels as, ready to be broken."""
    return msgpack.unpackb(encode(make_request(robot_id, seq, history=history)), raw=False)


def pack(body: Any) -> bytes:
    return msgpack.packb(body, use_bin_type=True)


def with_field(**changes: Any) -> bytes:
    body = valid_map()
    body.update(changes)
    return pack(body)


def with_array(name: str, **changes: Any) -> bytes:
    body = valid_map()
    body[name] = {**body[name], **changes}
    return pack(body)


@dataclass
class Live:
    """One live server, a fuzzing session, a good stream; `check` sends one bad input."""

    server: ServerProcess
    session: Any
    stream: StreamProcess
    stream_stats: dict[str, Any] | None = None
    counts: Counter[str] = field(default_factory=Counter)
    failures: list[str] = field(default_factory=list)
    codes: Counter[str] = field(default_factory=Counter)

    def check(
        self,
        category: str,
        payload: bytes,
        expect: set[str] | None = None,
        key: str | None = None,
        label: str = "",
    ) -> Any:
        self.counts[category] += 1
        replies = query(self.session, key or KEYS.infer(FUZZ_ID), payload, timeout=5.0)
        what = f"{category}/{label or len(payload)}"
        if len(replies) != 1:
            self.failures.append(f"{what}: {len(replies)} replies {replies!r:.200}")
            return None
        reply = replies[0]
        if expect is not None and not isinstance(reply, ErrorReply):
            self.failures.append(f"{what}: expected an error reply, got {reply!r:.200}")
            return reply
        if isinstance(reply, ErrorReply):
            self.codes[reply.code] += 1
            allowed = ANY_BUT_INTERNAL if expect is None else expect
            if reply.code not in allowed or reply.server_id != "srv-proc":
                self.failures.append(f"{what}: code {reply.code} not in {sorted(allowed)}")
        elif not isinstance(reply, InferenceReply):
            self.failures.append(f"{what}: undecodable reply {reply!r:.100}")
        return reply

    def assert_clean(self) -> None:
        failures, self.failures = self.failures, []
        assert not failures, "\n".join(failures[:20])


@pytest.fixture(scope="module")
def live(
    tiny_checkpoints: Any, tmp_path_factory: pytest.TempPathFactory, report: Any
) -> Iterator[Live]:
    """`diffuseloco serve` in a child process, a fuzzing session here, a good robot in a third."""
    import shutil

    directory = tmp_path_factory.mktemp("fuzz-ckpts")
    for path in tiny_checkpoints:
        shutil.copy(path, directory / path.name)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    server = serve_process(directory, endpoint, directory / "server.log").start()
    stream = None
    try:
        with open_session(ZenohConfig(mode="peer", connect=(endpoint,))) as session:
            wait_for_server(session, KEYS)
            stream = StreamProcess(endpoint, "good-0", rate_hz=50.0, history=H).start()
            time.sleep(0.5)  # a clean baseline before the fuzzing starts
            live = Live(server, session, stream)
            yield live
            if live.stream_stats is None:
                live.stream_stats = stream.stop()[0]
            report.add("wire_inputs_per_category", **dict(live.counts))
            report.add("wire_error_codes_seen", **dict(live.codes))
            report.add("wire_good_stream", **live.stream_stats)
    finally:
        server.stop()


# --- categories ---------------------------------------------------------------------------------


def test_malformed_msgpack(live: Live) -> None:
    good = encode(make_request(FUZZ_ID, 3))
    cases = [b"", b"\xc1", b"\xff" * 16, b"\x00" * 100, b"\xdf\xff\xff\xff\xff"]
    cases += [good[:cut] for cut in range(1, len(good), 41)]  # truncated at many points
    cases += [pack(v) for v in ([1, 2], 42, "infer_request", None, b"\x01", 1.5, True, [])]
    cases += [b"\x91" * 200_000 + b"\xc0"]  # 200 000 nested arrays: msgpack's stack limit
    cases += [pack({1: 2}), pack({"version": 1, "kind": "infer_request", 3: 4})]
    cases += [pack({"version": 1, "kind": "infer_request", "seq": msgpack.ExtType(5, b"x")})]
    for payload in cases:
        live.check("malformed", payload, DECODE_CODES)
    live.assert_clean()

    @settings(max_examples=150, deadline=None, database=None)
    @given(st.binary(max_size=2048))
    def random_bytes(payload: bytes) -> None:
        live.check("malformed", payload, DECODE_CODES)

    random_bytes()
    live.assert_clean()


def test_wrong_versions(live: Live) -> None:
    for version in (0, 2, 99, -1, 2**32, 2**64 - 1, -(2**63), "1", 1.0, True, None, [1], b"\x01"):
        live.check(
            "version", with_field(version=version), {"unsupported_version"}, label=repr(version)
        )
    body = valid_map()
    del body["version"]
    live.check("version", pack(body), {"unsupported_version"}, label="missing")
    live.assert_clean()


def test_wrong_kinds_fields_and_types(live: Live) -> None:
    # Another message's kind over a request's fields fails that kind's field check first.
    for kind in ("infer_reply", "goal"):
        live.check("fields", with_field(kind=kind), {"unknown_field"}, label=repr(kind))
    for kind in ("", None, 1, "INFER_REQUEST", "infer_request\x00"):
        live.check("fields", with_field(kind=kind), {"wrong_kind"}, label=repr(kind))
    telemetry = Telemetry(
        FUZZ_ID, 1, time.time(), np.zeros(3), np.zeros(3), np.zeros(3), [True] * 4, "policy", 1.0, 0
    )
    for message in (Goal(FUZZ_ID, 0.1, 0.0, 0.27), ErrorReply("internal", "x", "s"), telemetry):
        live.check("fields", encode(message), {"wrong_kind"}, label=type(message).__name__)
    for name in ("robot_id", "seq", "tick", "sent_at", "deadline", "states", "actions", "goals"):
        body = valid_map()
        del body[name]
        live.check("fields", pack(body), {"missing_field"}, label=f"no {name}")
    live.check("fields", with_field(extra=1), {"unknown_field"}, label="extra")
    live.check("fields", with_field(**{"x" * 5000: 1}), {"unknown_field"}, label="long key")
    for value in ("1", 1.5, True, None, [1], {"a": 1}, b"1"):
        live.check("fields", with_field(seq=value), {"bad_type"}, label=f"seq={value!r}")
        live.check("fields", with_field(sent_at=value if value != 1.5 else "x"), {"bad_type"})
    for seq in (-1, 2**63, 2**64 - 1, -(2**63)):
        live.check("fields", with_field(seq=seq), {"out_of_range"}, label=f"seq={seq}")
    live.check("fields", with_field(sent_at=-1.0), {"out_of_range"})
    live.check("fields", with_field(deadline=1e300), {"out_of_range"})
    live.assert_clean()


def test_wrong_shapes_and_dtypes(live: Live) -> None:
    for dtype in ("<f8", ">f4", "f4", "<i4", "float32", "", None, 4, b"<f4", "<f2"):
        live.check(
            "shape_dtype", with_array("states", dtype=dtype), {"bad_dtype"}, label=repr(dtype)
        )
    bad_shapes: list[Any] = [
        [H, 29], [H, 31], [H + 1, 30], [0, 30], [65, 30], [-1, 30], [H], [H, 30, 1], [],
        "8,30", [8.0, 30], [True, 30], [2**62, 30], [H, -30], None,
    ]  # fmt: skip
    for shape in bad_shapes:
        live.check(
            "shape_dtype", with_array("states", shape=shape), {"bad_shape"}, label=repr(shape)
        )
    for data in (b"", b"\x00" * (4 * H * 30 - 1), b"\x00" * (4 * H * 30 + 4), "x" * 960, None, 0):
        live.check("shape_dtype", with_array("goals", data=data), {"bad_shape"})
    for array in ([0.0] * 30, b"\x00" * 960, None, 3.0, {"dtype": "<f4", "shape": [H, 30]}):
        live.check("shape_dtype", with_field(states=array), {"bad_type"}, label=repr(array)[:20])
    live.check("shape_dtype", with_array("actions", extra=1), {"bad_type"}, label="extra key")
    # Consistent but not what the model wants: the model's history is 8.
    for history in (1, 6, 64):
        payload = encode(make_request(FUZZ_ID, 5, history=history))
        live.check("shape_dtype", payload, {"model_mismatch"}, label=f"h={history}")
    live.assert_clean()


def test_nan_and_inf(live: Live) -> None:
    signalling = struct.unpack("<f", struct.pack("<I", 0x7FA00000))[0]
    for name in ("states", "actions", "goals"):
        for bad in (math.nan, math.inf, -math.inf, signalling):
            for index in (0, -1):
                request = make_request(FUZZ_ID, 9)
                getattr(request, name).reshape(-1)[index] = bad
                live.check(
                    "nan_inf", encode(request), {"not_finite"}, label=f"{name}[{index}]={bad}"
                )
    for name in ("sent_at", "deadline"):
        for bad in (math.nan, math.inf, -math.inf):
            live.check("nan_inf", with_field(**{name: bad}), {"not_finite"}, label=f"{name}={bad}")
    live.assert_clean()


def test_huge_payloads(live: Live) -> None:
    # Just over the protocol's limit, then far beyond zenoh's 64 KiB batch (fragmented on the wire).
    for size in (MAX_PAYLOAD_BYTES + 1, 2 * 65_536, 1 << 20, 8 << 20):
        live.check("huge", b"\x00" * size, {"payload_too_large"}, label=f"zeros {size}")
        body = valid_map()
        body["states"] = {**body["states"], "data": b"\x01" * size}
        live.check("huge", pack(body), {"payload_too_large"}, label=f"request {size}")
    live.assert_clean()


UNICODE_IDS = [
    "ロボット", "go1\x00", "go1/../x", "*", "**", "$*", "go1 ", " go1", "g\u043e1", "\u202ego1",
    "😀", "a" * 65, "", "-go1", ".", "go1\n", "go1\ud800".encode("utf-8", "surrogatepass").decode("utf-8", "replace"),
]  # fmt: skip


def test_unicode_robot_ids_in_payload_and_key(live: Live) -> None:
    for robot_id in UNICODE_IDS:
        live.check(
            "unicode_id", with_field(robot_id=robot_id), {"bad_robot_id"}, label=repr(robot_id)
        )
    for robot_id in ("ロボット", "😀", "g\u043e1", "a" * 65, "-x", "x y", "*", "**", "\u202ex"):
        key = f"{KEYS.prefix}/policy/infer/{robot_id}"
        # The payload names a valid robot; the key does not (or is a wildcard).
        live.check(
            "unicode_id", with_field(robot_id="fuzz-2"), {"bad_robot_id"}, key=key, label=key
        )
    # A valid key for another robot than the payload's: refused, so no robot can ask as another.
    live.check("unicode_id", with_field(robot_id="fuzz-2"), {"bad_robot_id"}, label="mismatch")
    # Keys zenoh itself refuses never leave the client.
    for bad_key in (f"{KEYS.prefix}/policy/infer/a#b", f"{KEYS.prefix}/policy/infer/"):
        live.counts["unicode_id"] += 1
        with pytest.raises(zenoh.ZError):
            query(live.session, bad_key, b"x", timeout=1.0)
    live.assert_clean()


def test_structured_mutations(live: Live) -> None:
    """Hypothesis replaces, deletes or adds one field (or one array sub-field) with any value."""
    values = st.recursive(
        st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats()
        | st.text(max_size=40) | st.binary(max_size=64),
        lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
        max_leaves=8,
    )  # fmt: skip
    names = sorted(valid_map())
    array_names = ["states", "actions", "goals"]

    @settings(
        max_examples=250,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(st.sampled_from(["replace", "delete", "add", "array"]), st.data())
    def mutate(how: str, data: st.DataObject) -> None:
        body = valid_map()
        if how == "replace":
            body[data.draw(st.sampled_from(names))] = data.draw(values)
        elif how == "delete":
            del body[data.draw(st.sampled_from(names))]
        elif how == "add":
            body[data.draw(st.text(max_size=16))] = data.draw(values)
        else:
            name = data.draw(st.sampled_from(array_names))
            part = data.draw(st.sampled_from(["dtype", "shape", "data"]))
            body[name] = {**body[name], part: data.draw(values)}
        live.check("structured", pack(body), None)

    mutate()
    live.assert_clean()


def test_concurrent_burst_of_bad_input(live: Live) -> None:
    """300 bad queries at once: each answered exactly once (OVERLOADED allowed), none lost."""
    answers: Counter[int] = Counter()
    finished = threading.Event()
    lock = threading.Lock()
    done = [0]
    n = 300
    payloads = [b"\xc1", with_field(version=2), with_array("states", shape=[1, 1])]

    def on_result(i: int, _result: Any) -> None:
        with lock:
            answers[i] += 1

    def on_done() -> None:
        with lock:
            done[0] += 1
            if done[0] == n:
                finished.set()

    client = InferenceClient(live.session, KEYS, FUZZ_ID)
    for i in range(n):
        sent = client.send(
            payloads[i % len(payloads)], 10.0, lambda r, i=i: on_result(i, r), on_done
        )
        assert sent, f"query {i} not sent"
    assert finished.wait(20.0), f"{n - done[0]} queries never ended"
    live.counts["concurrent_burst"] += n
    assert len(answers) == n and set(answers.values()) == {1}, answers.most_common(3)


def test_replays_and_out_of_order_sequence_numbers(live: Live) -> None:
    replayed = make_request(FUZZ_ID, 100, tick=200)
    payload = encode(replayed)
    replies = [live.check("replay", payload, label="replay") for _ in range(5)]
    assert all(isinstance(r, InferenceReply) and (r.seq, r.tick) == (100, 200) for r in replies)
    for seq in (50, 49, 10, 51, 1):  # out of order
        reply = live.check(
            "replay", encode(make_request(FUZZ_ID, seq, tick=seq)), label=f"seq {seq}"
        )
        assert isinstance(reply, InferenceReply) and (reply.seq, reply.tick) == (seq, seq)
    expired = make_request(FUZZ_ID, 101, deadline_s=-0.5)  # a replay of an old, expired request
    live.check("replay", encode(expired), {"deadline_expired"}, label="expired")
    live.assert_clean()
    # What the robot makes of the replayed replies: only the first is ever used.
    buffer = PlanBuffer()
    plans = [Plan(r.seq, r.tick, r.actions) for r in replies]
    assert buffer.offer(plans[0], now_tick=199) is Verdict.ACCEPTED
    assert {buffer.offer(p, now_tick=199) for p in plans[1:]} == {Verdict.DUPLICATE}
    assert buffer.lookup(200) is not None
    older = Plan(99, 199, replies[0].actions)
    assert buffer.offer(older, now_tick=200) is Verdict.STALE


def test_server_survived_and_the_good_stream_kept_its_deadlines(live: Live, report: Any) -> None:
    """Runs last in this module: the server is up, nothing crashed, the good robot was served."""
    import httpx

    assert live.server.proc is not None and live.server.proc.poll() is None, "server died"
    assert httpx.get(f"{live.server.url}/health", timeout=5.0).status_code == 200
    metrics = httpx.get(f"{live.server.url}/metrics", timeout=5.0).text
    internal = metric_value(metrics, "diffuseloco_infer_errors_total", code="internal")
    assert internal == 0
    assert "Traceback" not in live.server.log(), live.server.log()[-3000:]
    stats = live.stream_stats = live.stream.stop()[0]
    report.add("wire_fuzz_summary", inputs=sum(live.counts.values()), internal_errors=internal)
    assert stats["sent"] > 100
    assert stats["duplicates"] == 0 and stats["mismatched"] == 0 and stats["no_answer"] == 0
    # Error replies to the good robot would mean bad input leaked into its service.
    assert set(stats["errors"]) <= {"deadline_expired"}, stats["errors"]
    # Starvation, not speed, is what this test can judge: the fuzzer, its 300-query burst and the
    # good stream share two cores with the server, so how many answers come a little late is a
    # property of the host (CI saw 33 of 368, every one answered, p99 28 ms). That figure goes to
    # the report; latency is measured in bench/. A server that let bad input block the good
    # stream's requests would miss most of them, and would fail here.
    assert stats["misses"] <= 0.2 * stats["sent"], stats
    assert stats["latency_ms"]["p50"] < 20.0, stats
