"""The Zenoh side against a real in-process server: replies, error codes, deadlines, overload,
batching, and two replicas serving several robots."""

from __future__ import annotations

import collections
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from protocol import ErrorCode, ErrorReply, Goal, InferenceReply, KeySpace, encode
from protocol.session import ZenohConfig, open_session
from robot_client.request_stream import make_request, wait_for_server
from server.engine import NoiseSource
from server.process import free_port
from server.runner import RunningServer
from tests.support.onnx_models import HISTORY
from tests.support.queries import answers, ask, send

KEYS = KeySpace()


def test_valid_request_gets_one_tagged_reply(server: RunningServer, robot_session: Any) -> None:
    wait_for_server(robot_session, KEYS, history=HISTORY)
    request = make_request("go1", seq=42, history=HISTORY)
    replies = ask(robot_session, KEYS, request)
    assert len(replies) == 1
    reply = replies[0]
    assert isinstance(reply, InferenceReply)
    assert (reply.robot_id, reply.seq, reply.tick) == ("go1", 42, request.tick)
    assert reply.checkpoint_id == server.context.registry.active.checkpoint_id
    assert reply.server_id == "srv-test" and reply.batch_size >= 1
    assert reply.actions.shape == (4, 12) and np.isfinite(reply.actions).all()
    assert reply.queue_ms >= 0 and reply.infer_ms >= 0


def _tampered(**changes: Any) -> bytes:
    request = make_request("r1", history=HISTORY)
    for name, value in changes.items():
        setattr(request, name, value)
    return encode(request)


@pytest.mark.parametrize(
    ("make_payload", "code"),
    [
        (lambda: b"", ErrorCode.MALFORMED),
        (lambda: b"\xc1garbage", ErrorCode.MALFORMED),
        (lambda: encode(Goal("r1", 0.1, 0.0, 0.27)), ErrorCode.WRONG_KIND),
        (lambda: _tampered(states=np.zeros((4, 29), np.float32)), ErrorCode.BAD_SHAPE),
        (lambda: _tampered(states=np.full((4, 30), np.nan, np.float32)), ErrorCode.NOT_FINITE),
        (lambda: _tampered(robot_id="someone-else"), ErrorCode.BAD_ROBOT_ID),
        (lambda: _tampered(version=99), ErrorCode.UNSUPPORTED_VERSION),
        (lambda: b"\x00" * 70_000, ErrorCode.PAYLOAD_TOO_LARGE),
        (lambda: encode(make_request("r1", history=6)), ErrorCode.MODEL_MISMATCH),
        (
            lambda: encode(make_request("r1", deadline_s=-1.0, history=HISTORY)),
            ErrorCode.DEADLINE_EXPIRED,
        ),
    ],
)
def test_bad_requests_get_error_codes(
    server: RunningServer, robot_session: Any, make_payload: Callable[[], bytes], code: ErrorCode
) -> None:
    wait_for_server(robot_session, KEYS, history=HISTORY)
    replies = answers(send(robot_session, KEYS.infer("r1"), make_payload()).results())
    assert len(replies) == 1
    error = replies[0]
    assert isinstance(error, ErrorReply) and error.code == code.value
    assert error.server_id == "srv-test"
    # the server keeps serving
    assert isinstance(
        ask(robot_session, KEYS, make_request("r1", seq=2, history=HISTORY))[0], InferenceReply
    )
    errors = server.context.metrics.errors.labels(code=code.value)._value.get()
    assert errors == 1


def test_no_model_answers_no_model(
    server_factory: Callable[..., RunningServer], robot_session: Any, tmp_path: Any
) -> None:
    empty = tmp_path / "empty"
    server_factory(ckpt_dir=empty, checkpoint=None)
    deadline = time.monotonic() + 10
    replies: list[Any] = []
    while not replies and time.monotonic() < deadline:
        replies = ask(robot_session, KEYS, make_request("r1", history=HISTORY), timeout=0.5)
    assert isinstance(replies[0], ErrorReply) and replies[0].code == ErrorCode.NO_MODEL.value


def test_overload_is_shed(server_factory: Callable[..., RunningServer], robot_session: Any) -> None:
    server = server_factory(queue_size=2, max_batch=1, max_wait_ms=0.0)
    wait_for_server(robot_session, KEYS, history=HISTORY)
    engine = server.context.registry.active.engine
    real_infer = engine.infer

    def slow_infer(*args: Any) -> np.ndarray:
        time.sleep(0.15)
        return real_infer(*args)

    engine.infer = slow_infer  # type: ignore[method-assign]
    handlers = [
        send(
            robot_session,
            KEYS.infer("r1"),
            encode(make_request("r1", seq=i, history=HISTORY)),
            timeout=5.0,
        )
        for i in range(10)
    ]
    results = [answers(h.results()) for h in handlers]
    assert all(len(r) == 1 for r in results), "every request answered exactly once"
    codes = collections.Counter(
        r[0].code if isinstance(r[0], ErrorReply) else "ok" for r in results
    )
    assert codes[ErrorCode.OVERLOADED.value] >= 5 and codes["ok"] >= 1
    assert set(codes) <= {"ok", ErrorCode.OVERLOADED.value}


def test_concurrent_requests_are_batched_with_per_robot_noise(
    server_factory: Callable[..., RunningServer], robot_session: Any
) -> None:
    server = server_factory(max_wait_ms=100.0, seed=3)
    engine = server.context.registry.active.engine
    wait_for_server(
        robot_session, KEYS, history=HISTORY
    )  # robot "warmup" draws noise; the robots below do not
    robots = [f"r{i}" for i in range(4)]
    requests = [make_request(r, seed=i, history=HISTORY) for i, r in enumerate(robots)]
    handlers = [send(robot_session, KEYS.infer(q.robot_id), encode(q)) for q in requests]
    replies = [answers(h.results()) for h in handlers]
    assert max(r[0].batch_size for r in replies) > 1
    noise = NoiseSource(seed=3)
    for request, (reply,) in zip(requests, replies, strict=True):
        expected = engine.infer_one(
            request.states,
            request.actions,
            request.goals,
            noise.draw(request.robot_id, request.seq, engine.noise_shape),
        )
        np.testing.assert_allclose(reply.actions, expected, rtol=1e-5, atol=1e-6)


def test_two_replicas_answer_each_request_exactly_once(
    server_factory: Callable[..., RunningServer],
) -> None:
    endpoints = [f"tcp/127.0.0.1:{free_port()}" for _ in range(2)]
    servers = [
        server_factory(zenoh_listen=ep, server_id=f"srv-{i}") for i, ep in enumerate(endpoints)
    ]
    ids = {s.context.registry.active.checkpoint_id for s in servers}
    assert len(ids) == 1
    config = ZenohConfig(mode="peer", connect=tuple(endpoints))
    counts: collections.Counter[tuple[str, int]] = collections.Counter()
    served: collections.Counter[str] = collections.Counter()
    with open_session(config) as r0, open_session(config) as r1, open_session(config) as r2:
        sessions = {"robot-0": r0, "robot-1": r1, "robot-2": r2}
        for session in sessions.values():
            # both replicas reachable before counting
            wait_for_server(session, KEYS, history=HISTORY)
        for seq in range(1, 41):
            handlers = [
                (rid, send(s, KEYS.infer(rid), encode(make_request(rid, seq=seq, history=HISTORY))))
                for rid, s in sessions.items()
            ]
            for rid, handler in handlers:
                for reply in answers(handler.results()):
                    assert isinstance(reply, InferenceReply) and reply.robot_id == rid
                    assert reply.checkpoint_id in ids
                    counts[(rid, reply.seq)] += 1
                    served[reply.server_id] += 1
    assert len(counts) == 3 * 40
    assert set(counts.values()) == {1}, "no request answered twice, none lost"
    assert set(served) <= {"srv-0", "srv-1"}
