"""Round trips and validation of the msgpack codec (property-based)."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from protocol import (
    CheckpointInfo,
    ErrorCode,
    ErrorReply,
    Goal,
    InferenceReply,
    InferenceRequest,
    ProtocolError,
    RobotState,
    Telemetry,
    decode,
    decode_any,
    encode,
)
from protocol.codec import MAX_PAYLOAD_BYTES
from protocol.spaces import ACTION_DIM, GAIT_LABELS, GOAL_DIM, NUM_JOINTS, STATE_DIM

ids = st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,20}", fullmatch=True)
finite32 = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False, width=32)
times = st.floats(0.0, 1e10, allow_nan=False)
ms = st.floats(-1.0, 1e6, allow_nan=False)
counts = st.integers(0, 2**40)


def arrays(*shape: int):
    return hnp.arrays(np.float32, shape, elements=finite32)


@st.composite
def requests(draw):
    h = draw(st.integers(1, 16))
    return InferenceRequest(
        robot_id=draw(ids),
        seq=draw(counts),
        tick=draw(counts),
        sent_at=draw(times),
        deadline=draw(times),
        states=draw(arrays(h, STATE_DIM)),
        actions=draw(arrays(h, ACTION_DIM)),
        goals=draw(arrays(h, GOAL_DIM)),
    )


@st.composite
def replies(draw):
    n = draw(st.integers(1, 8))
    return InferenceReply(
        robot_id=draw(ids),
        seq=draw(counts),
        tick=draw(counts),
        actions=draw(arrays(n, ACTION_DIM)),
        checkpoint_id=draw(st.text(max_size=40)),
        server_id=draw(ids),
        queue_ms=draw(ms),
        infer_ms=draw(ms),
        batch_size=draw(st.integers(1, 64)),
    )


error_replies = st.builds(
    ErrorReply,
    code=st.sampled_from([c.value for c in ErrorCode]),
    message=st.text(max_size=200),
    server_id=ids,
    robot_id=st.none() | st.text(max_size=50),
    seq=st.none() | counts,
)
goals = st.builds(
    Goal,
    robot_id=ids,
    vx=st.floats(-3, 3),
    yaw_rate=st.floats(-3, 3),
    height=st.floats(0.1, 0.5),
    seq=counts,
    issued_at=times,
)
robot_states = st.builds(
    RobotState,
    robot_id=ids,
    episode=counts,
    tick=counts,
    time=times,
    state=arrays(STATE_DIM),
    action=arrays(ACTION_DIM),
    goal=arrays(GOAL_DIM),
)
telemetries = st.builds(
    Telemetry,
    robot_id=ids,
    tick=counts,
    time=times,
    base_lin_vel=arrays(3),
    base_ang_vel=arrays(3),
    goal=arrays(GOAL_DIM),
    contacts=st.lists(st.booleans(), min_size=4, max_size=4),
    mode=st.sampled_from(["policy", "plan_buffer", "safe"]),
    latency_ms=ms,
    deadline_misses=counts,
    mode_changes=st.dictionaries(st.sampled_from(["policy", "plan_buffer", "safe"]), counts),
    checkpoint_id=st.text(max_size=40),
    fallen=st.booleans(),
    base_pos=arrays(3),
    base_quat=arrays(4),
    joint_pos=arrays(NUM_JOINTS),
    gait=st.sampled_from(("",) + GAIT_LABELS),
)
checkpoint_infos = st.builds(
    CheckpointInfo,
    name=st.text(max_size=60),
    checkpoint_id=st.text(max_size=40),
    size_bytes=counts,
    metadata=st.dictionaries(
        st.text(max_size=10), st.integers(-(2**63), 2**63 - 1) | st.text(max_size=10), max_size=5
    ),
    active=st.booleans(),
)
messages = st.one_of(
    requests(), replies(), error_replies, goals, robot_states, telemetries, checkpoint_infos
)


def _assert_same(a, b) -> None:
    assert type(a) is type(b)
    for name, value in vars(a).items():
        other = getattr(b, name)
        if isinstance(value, np.ndarray):
            assert other.dtype == np.float32 and other.shape == value.shape
            assert other.tobytes() == value.tobytes(), name  # bit-exact
        else:
            assert other == value, name


@settings(max_examples=300, deadline=None)
@given(messages)
def test_every_message_round_trips_bit_exactly(message) -> None:
    decoded = decode(encode(message), type(message))
    _assert_same(message, decoded)
    assert encode(decoded) == encode(message)


@settings(max_examples=200, deadline=None)
@given(requests(), st.data())
def test_mutated_bytes_raise_only_protocol_error(request, data) -> None:
    raw = bytearray(encode(request))
    for _ in range(data.draw(st.integers(1, 8))):
        index = data.draw(st.integers(0, len(raw) - 1))
        raw[index] = data.draw(st.integers(0, 255))
    try:
        decode(bytes(raw), InferenceRequest)
    except ProtocolError as exc:
        assert isinstance(exc.code, ErrorCode)


def test_ten_thousand_fuzzed_inputs_raise_only_the_documented_error() -> None:
    """Random bytes, random msgpack values and mutated valid requests: only ProtocolError escapes."""
    rng = np.random.default_rng(0)
    valid = encode(
        InferenceRequest(
            "go1-0",
            1,
            2,
            1.0,
            2.0,
            np.zeros((8, STATE_DIM), np.float32),
            np.zeros((8, ACTION_DIM), np.float32),
            np.zeros((8, GOAL_DIM), np.float32),
        )
    )
    body = msgpack.unpackb(valid)
    outcomes = {"ok": 0, "protocol_error": 0}
    junk_values = [
        None,
        True,
        -1,
        2**64 - 1,
        1.5,
        math.nan,
        "x" * 3,
        b"\x00" * 5,
        [],
        {},
        [1, 2],
        {"a": 1},
    ]
    for i in range(10_000):
        kind = i % 4
        if kind == 0:
            data = rng.bytes(int(rng.integers(0, 300)))
        elif kind == 1:
            raw = bytearray(valid)
            for _ in range(int(rng.integers(1, 10))):
                raw[int(rng.integers(0, len(raw)))] = int(rng.integers(0, 256))
            data = bytes(raw)
        elif kind == 2:
            mutated = dict(body)
            key = list(mutated)[int(rng.integers(0, len(mutated)))]
            mutated[key] = junk_values[int(rng.integers(0, len(junk_values)))]
            data = msgpack.packb(mutated)
        else:
            mutated = {k: v for k, v in body.items() if rng.random() > 0.2}
            if rng.random() < 0.3:
                mutated["extra"] = 1
            data = msgpack.packb(mutated)
        try:
            decode(data, InferenceRequest)
            outcomes["ok"] += 1
        except ProtocolError as exc:
            assert isinstance(exc.code, ErrorCode)
            outcomes["protocol_error"] += 1
    assert sum(outcomes.values()) == 10_000
    # Byte flips inside array data and dropped-nothing maps still decode; most inputs must not.
    assert outcomes["protocol_error"] > 7_000


def _request(**overrides) -> InferenceRequest:
    fields = dict(
        robot_id="go1-0",
        seq=1,
        tick=2,
        sent_at=1.0,
        deadline=2.0,
        states=np.zeros((8, STATE_DIM), np.float32),
        actions=np.zeros((8, ACTION_DIM), np.float32),
        goals=np.zeros((8, GOAL_DIM), np.float32),
    )
    fields.update(overrides)
    return InferenceRequest(**fields)


def _body(**overrides) -> bytes:
    body = msgpack.unpackb(encode(_request()))
    body.update(overrides)
    return msgpack.packb(body)


@pytest.mark.parametrize(
    ("payload", "code"),
    [
        (b"\xc1", ErrorCode.MALFORMED),
        (msgpack.packb([1, 2, 3]), ErrorCode.MALFORMED),
        (b"\x00" * (MAX_PAYLOAD_BYTES + 1), ErrorCode.PAYLOAD_TOO_LARGE),
        (_body(version=99), ErrorCode.UNSUPPORTED_VERSION),
        (_body(version=True), ErrorCode.UNSUPPORTED_VERSION),
        (_body(kind="nope"), ErrorCode.WRONG_KIND),
        (encode(Goal("go1-0", 0.1, 0.0, 0.27)), ErrorCode.WRONG_KIND),
        (_body(extra=1), ErrorCode.UNKNOWN_FIELD),
        (_body(seq="1"), ErrorCode.BAD_TYPE),
        (_body(seq=-1), ErrorCode.OUT_OF_RANGE),
        (_body(robot_id="a/b"), ErrorCode.BAD_ROBOT_ID),
        (_body(robot_id="robot\u00e9"), ErrorCode.BAD_ROBOT_ID),
        (_body(robot_id="*"), ErrorCode.BAD_ROBOT_ID),
        (_body(sent_at=math.inf), ErrorCode.NOT_FINITE),
    ],
)
def test_bad_requests_get_stable_codes(payload: bytes, code: ErrorCode) -> None:
    with pytest.raises(ProtocolError) as info:
        decode(payload, InferenceRequest)
    assert info.value.code is code


def _telemetry(**kwargs) -> Telemetry:
    zeros3 = np.zeros(3, np.float32)
    goal = np.zeros(GOAL_DIM, np.float32)
    return Telemetry("go1", 3, 1.0, zeros3, zeros3, goal, [True] * 4, "policy", 2.0, 0, **kwargs)


def test_telemetry_from_an_older_sender_decodes_with_the_pose_defaults() -> None:
    """The pose and gait fields are additive: a sender that predates them still decodes."""
    body = msgpack.unpackb(encode(_telemetry()))
    for name in ("base_pos", "base_quat", "joint_pos", "gait"):
        del body[name]
    old = decode(msgpack.packb(body), Telemetry)
    assert old.base_quat.tolist() == [1.0, 0.0, 0.0, 0.0] and old.gait == ""
    assert old.joint_pos.shape == (NUM_JOINTS,) and not old.base_pos.any()


def test_unknown_gait_label_is_refused() -> None:
    with pytest.raises(ProtocolError) as info:
        decode(encode(_telemetry(gait="gallop")), Telemetry)
    assert info.value.code is ErrorCode.OUT_OF_RANGE


def test_missing_field() -> None:
    body = msgpack.unpackb(encode(_request()))
    del body["states"]
    with pytest.raises(ProtocolError) as info:
        decode(msgpack.packb(body), InferenceRequest)
    assert info.value.code is ErrorCode.MISSING_FIELD


@pytest.mark.parametrize(
    ("array_field", "code"),
    [
        ({"dtype": "<f8", "shape": [8, 30], "data": b"\x00" * 8 * 240}, ErrorCode.BAD_DTYPE),
        ({"dtype": "<f4", "shape": [8, 29], "data": b"\x00" * 4 * 232}, ErrorCode.BAD_SHAPE),
        ({"dtype": "<f4", "shape": [7, 30], "data": b"\x00" * 4 * 210}, ErrorCode.BAD_SHAPE),
        ({"dtype": "<f4", "shape": [8, 30], "data": b"\x00" * 10}, ErrorCode.BAD_SHAPE),
        ({"dtype": "<f4", "shape": [0, 30], "data": b""}, ErrorCode.BAD_SHAPE),
        ([1, 2, 3], ErrorCode.BAD_TYPE),
    ],
)
def test_bad_arrays(array_field, code: ErrorCode) -> None:
    with pytest.raises(ProtocolError) as info:
        decode(_body(states=array_field), InferenceRequest)
    assert info.value.code is code


def test_nan_in_array_is_refused() -> None:
    states = np.zeros((8, STATE_DIM), np.float32)
    states[3, 4] = np.nan
    with pytest.raises(ProtocolError) as info:
        decode(encode(_request(states=states)), InferenceRequest)
    assert info.value.code is ErrorCode.NOT_FINITE


def test_non_bytes_payload() -> None:
    with pytest.raises(ProtocolError) as info:
        decode_any(12345)  # type: ignore[arg-type]
    assert info.value.code is ErrorCode.MALFORMED


def test_arrays_are_float32_little_endian() -> None:
    body = msgpack.unpackb(encode(_request(states=np.ones((8, STATE_DIM), np.float64))))
    assert body["states"]["dtype"] == "<f4"
    assert body["states"]["data"][:4] == np.float32(1.0).tobytes()
