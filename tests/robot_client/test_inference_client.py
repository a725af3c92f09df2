"""The one inference client: how each kind of answer is classified, over real Zenoh on loopback.

A real queryable started in the test answers with a plan, a server error, garbage, two replies,
or nothing at all; the client must call each what it is (OK / ERROR with the code / TRANSPORT).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from protocol import ErrorCode, ErrorReply, InferenceReply, KeySpace, decode, encode
from protocol.messages import CheckpointInfo, InferenceRequest
from protocol.session import ZenohConfig, open_session
from robot_client.inference_client import (
    TRANSPORT_CODE,
    InferenceClient,
    InferenceResult,
    Outcome,
    classify,
)
from robot_client.remote_policy import RemotePolicy, RemotePolicyError
from robot_client.request_stream import make_request

KEYS = KeySpace()


def _plan(request: InferenceRequest) -> bytes:
    return encode(
        InferenceReply(
            robot_id=request.robot_id,
            seq=request.seq,
            tick=request.tick,
            actions=np.full((4, 12), 0.5, np.float32),
            checkpoint_id="ckpt-a",
            server_id="srv-a",
            queue_ms=0.0,
            infer_ms=0.0,
            batch_size=1,
        )
    )


def _error(request: InferenceRequest) -> bytes:
    return encode(
        ErrorReply(ErrorCode.OVERLOADED.value, "queue full", "srv-a", request.robot_id, request.seq)
    )


# What the queryable does with each query: a function of the query and the decoded request.
Behaviour = Callable[[Any, InferenceRequest], None]
HELD: list[Any] = []  # queries kept alive (never answered) until the test's server closes

BEHAVIOURS: dict[str, Behaviour] = {
    "plan": lambda q, r: q.reply(q.key_expr, _plan(r)),
    "error": lambda q, r: q.reply_err(_error(r)),
    "garbage": lambda q, r: q.reply(q.key_expr, b"\xc1 not msgpack"),
    "wrong_kind": lambda q, r: q.reply(
        q.key_expr, encode(CheckpointInfo("a.onnx", "ckpt-a", 0, {}, active=True))
    ),
    "twice": lambda q, r: (q.reply(q.key_expr, _plan(r)), q.reply(q.key_expr, _plan(r))),
    "nothing": lambda q, r: HELD.append(q),  # took the query, never answers: Zenoh times it out
}


@pytest.fixture
def answering(zenoh_listener: ZenohConfig) -> Iterator[Callable[[str], None]]:
    """`answering("plan")`: a real queryable on every robot's inference key behaving so."""
    with open_session(zenoh_listener) as session:
        held: list[Any] = []

        def declare(behaviour: str) -> None:
            act = BEHAVIOURS[behaviour]

            def on_query(query: Any) -> None:
                act(query, decode(query.payload.to_bytes(), InferenceRequest))

            held.append(session.declare_queryable(KEYS.infer_all(), on_query, complete=True))

        yield declare
        HELD.clear()
        for queryable in held:
            queryable.undeclare()


@pytest.fixture
def client(zenoh_connector: ZenohConfig) -> Iterator[InferenceClient]:
    with open_session(zenoh_connector) as session:
        yield InferenceClient(session, KEYS, "go1-0")


def _query(client: InferenceClient, timeout: float = 2.0) -> list[InferenceResult]:
    assert client.wait_until_reachable(10.0)
    return client.query(make_request("go1-0", seq=7), timeout)


def test_a_plan_is_ok(answering, client: InferenceClient) -> None:
    answering("plan")
    (result,) = _query(client)
    assert result.outcome is Outcome.OK and result.ok
    assert result.reply is not None and result.reply.seq == 7
    assert result.actions.shape == (4, 12) and result.server_id == "srv-a"


def test_a_server_error_carries_its_code_and_message(answering, client: InferenceClient) -> None:
    answering("error")
    (result,) = _query(client)
    assert result.outcome is Outcome.ERROR and not result.ok
    assert (result.code, result.message) == (ErrorCode.OVERLOADED.value, "queue full")
    assert result.error is not None and result.error.seq == 7 and result.server_id == "srv-a"
    with pytest.raises(ValueError, match="server error"):
        _ = result.actions


@pytest.mark.parametrize(
    ("behaviour", "code"),
    [("garbage", ErrorCode.MALFORMED.value), ("wrong_kind", ErrorCode.WRONG_KIND.value)],
)
def test_an_answer_that_breaks_the_contract_is_an_error(
    answering, client: InferenceClient, behaviour: str, code: str
) -> None:
    answering(behaviour)
    (result,) = _query(client)
    assert result.outcome is Outcome.ERROR and result.code == code and result.error is None


def test_no_answer_is_a_transport_failure(answering, client: InferenceClient) -> None:
    """The queryable took the query and never answered: Zenoh ends it with its own error."""
    answering("nothing")
    (result,) = _query(client, timeout=0.3)
    assert result.outcome is Outcome.TRANSPORT and result.code == TRANSPORT_CODE
    assert "Timeout" in result.message and result.server_id is None


def test_no_queryable_gives_no_result(client: InferenceClient) -> None:
    assert client.query(make_request("go1-0"), timeout=0.3) == []
    assert not client.wait_until_reachable(0.2)


def test_every_reply_is_delivered_unconsolidated(answering, client: InferenceClient) -> None:
    """ConsolidationMode.NONE: two replies on one key both arrive (the caller drops duplicates)."""
    answering("twice")
    results = _query(client)
    assert [r.outcome for r in results] == [Outcome.OK, Outcome.OK]


def test_send_classifies_on_zenoh_threads(answering, client: InferenceClient) -> None:
    answering("error")
    assert client.wait_until_reachable(10.0)
    got: list[InferenceResult] = []
    done = threading.Event()
    assert client.send(make_request("go1-0", seq=3), 2.0, got.append, done.set)
    assert done.wait(5.0)
    assert [(r.outcome, r.code) for r in got] == [(Outcome.ERROR, ErrorCode.OVERLOADED.value)]


def test_send_without_a_queryable_only_finishes(client: InferenceClient) -> None:
    got: list[InferenceResult] = []
    done = threading.Event()
    assert client.send(make_request("go1-0"), 0.3, got.append, done.set)
    assert done.wait(5.0) and got == []


@pytest.mark.parametrize(
    ("behaviour", "timeout", "message"),
    [
        # It used to decode Zenoh's `Timeout` as a server error and call it undecodable.
        ("nothing", 0.3, r"^transport failure: Timeout"),
        ("error", 2.0, r"^server error \[overloaded\] queue full"),
    ],
)
def test_remote_policy_says_what_went_wrong(
    answering, zenoh_connector: ZenohConfig, behaviour: str, timeout: float, message: str
) -> None:
    answering(behaviour)
    with open_session(zenoh_connector) as session:
        policy = RemotePolicy(session, KEYS, history=8, horizon=4, timeout=timeout)
        policy.wait_until_served(10.0)
        request = make_request("eval")
        with pytest.raises(RemotePolicyError, match=message):
            policy(request.states, request.actions, request.goals)


def test_remote_policy_is_a_served_policy() -> None:
    """What `diffuseloco eval --via zenoh` reports about the serving is typed, not getattr'd."""
    from sim.evaluation.policies import SequencePolicy, ServedPolicy

    policy = RemotePolicy(None, KEYS, history=8, horizon=4)
    assert isinstance(policy, ServedPolicy) and isinstance(policy, SequencePolicy)


def test_classify_without_zenoh() -> None:
    request = make_request("go1-0", seq=2)
    now = time.monotonic()
    assert classify(True, _plan(request), now).outcome is Outcome.OK
    assert classify(False, _error(request), now).code == ErrorCode.OVERLOADED.value
    assert classify(False, b"Timeout", now).outcome is Outcome.TRANSPORT
    assert classify(True, b"", now).code == ErrorCode.MALFORMED.value
    # An error reply on the OK channel is still the server's error; a plan on the error channel
    # is no plan.
    assert classify(True, _error(request), now).outcome is Outcome.ERROR
    assert classify(False, _plan(request), now).code == ErrorCode.WRONG_KIND.value
