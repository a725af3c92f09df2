"""Key expressions and a real two-session Zenoh exchange on loopback TCP with scouting off."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from protocol import (
    InferenceReply,
    InferenceRequest,
    KeySpace,
    ProtocolError,
    Telemetry,
    decode,
    encode,
)
from protocol.session import ZenohConfig, open_session


def test_keys_under_one_prefix() -> None:
    keys = KeySpace("fleet/a")
    assert keys.infer("go1-0") == "fleet/a/policy/infer/go1-0"
    assert keys.goal("go1-0") == "fleet/a/robot/go1-0/goal"
    assert keys.state("go1-0") == "fleet/a/robot/go1-0/state"
    assert keys.telemetry("go1-0") == "fleet/a/robot/go1-0/telemetry"
    assert keys.server_alive("srv1") == "fleet/a/alive/server/srv1"
    assert keys.robot_alive("go1-0") == "fleet/a/alive/robot/go1-0"
    assert keys.robot_id_from(keys.telemetry("go1-7")) == "go1-7"
    assert keys.robot_id_from(keys.infer("go1-8")) == "go1-8"


@pytest.mark.parametrize(
    "bad", ["", "a/b", "*", "**", "a b", "$x", "é", "x" * 65, "-a", "go1\n", "go1-0\n"]
)
def test_ids_cannot_inject_key_syntax(bad: str) -> None:
    with pytest.raises(ProtocolError):
        KeySpace().infer(bad)


def test_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="prefix"):
        KeySpace("fleet\n")  # `$` alone would let a trailing newline through
    with pytest.raises(ValueError, match="mode"):
        ZenohConfig(mode="bogus")
    with pytest.raises(ValueError, match="endpoints"):
        ZenohConfig(connect=("127.0.0.1:7447",))


def test_lost_connect_links_are_retried_quickly(tmp_path) -> None:
    import json

    conf = ZenohConfig(connect=("tcp/127.0.0.1:7447",), connect_retry_ms=(50, 400)).to_zenoh()
    retry = json.loads(conf.get_json("connect"))["retry"]
    assert (retry["period_init_ms"], retry["period_max_ms"]) == (50, 400)
    for bad in ((0, 100), (500, 100)):
        with pytest.raises(ValueError, match="connect_retry_ms"):
            ZenohConfig(connect_retry_ms=bad)
    own = tmp_path / "zenoh.json5"
    own.write_text("{ connect: { retry: { period_init_ms: 2000, period_max_ms: 8000 } } }")
    conf = ZenohConfig(connect=("tcp/127.0.0.1:7447",), config_file=str(own)).to_zenoh()
    assert json.loads(conf.get_json("connect"))["retry"]["period_init_ms"] == 2000


def _get_with_warmup(session, key: str, payload: bytes, attempts: int = 50) -> list:
    """Right after connecting, routes may not exist yet: retry until a reply arrives."""
    for _ in range(attempts):
        replies = list(session.get(key, payload=payload, timeout=1.0))
        if replies:
            return replies
        time.sleep(0.1)
    return []


def test_query_and_publication_over_loopback(zenoh_listener, zenoh_connector) -> None:
    keys = KeySpace()
    received: list[Telemetry] = []
    got_one = threading.Event()

    def answer(query) -> None:
        request = decode(query.payload.to_bytes(), InferenceRequest)
        reply = InferenceReply(
            robot_id=request.robot_id,
            seq=request.seq,
            tick=request.tick,
            actions=np.full((4, 12), request.seq, np.float32),
            checkpoint_id="test",
            server_id="srv",
            queue_ms=0.0,
            infer_ms=0.0,
            batch_size=1,
        )
        query.reply(query.key_expr, encode(reply))

    def on_sample(sample) -> None:
        received.append(decode(sample.payload.to_bytes(), Telemetry))
        got_one.set()

    with open_session(zenoh_listener) as server, open_session(zenoh_connector) as robot:
        queryable = server.declare_queryable(keys.infer_all(), answer)
        subscriber = server.declare_subscriber(keys.telemetry_all(), on_sample)
        request = InferenceRequest(
            "go1-0",
            7,
            3,
            time.time(),
            time.time() + 1,
            np.zeros((8, 30), np.float32),
            np.zeros((8, 12), np.float32),
            np.zeros((8, 3), np.float32),
        )
        replies = _get_with_warmup(robot, keys.infer("go1-0"), encode(request))
        assert len(replies) == 1 and replies[0].ok is not None
        reply = decode(replies[0].ok.payload.to_bytes(), InferenceReply)
        assert reply.seq == 7 and reply.tick == 3 and np.all(reply.actions == 7)

        telemetry = Telemetry(
            "go1-0",
            3,
            time.time(),
            np.zeros(3),
            np.zeros(3),
            np.zeros(3),
            [True] * 4,
            "policy",
            0.2,
            0,
        )
        for _ in range(50):
            robot.put(keys.telemetry("go1-0"), encode(telemetry))
            if got_one.wait(0.1):
                break
        assert received and received[0].robot_id == "go1-0"
        subscriber.undeclare()
        queryable.undeclare()


def test_a_peer_told_nowhere_to_listen_listens_on_loopback_only() -> None:
    # zenoh's own default for a peer is tcp/[::]:0: every interface, so any host that can reach
    # the robot or the demo could join its network.
    doc = json.loads(str(ZenohConfig(mode="peer", connect=("tcp/127.0.0.1:7447",)).to_zenoh()))
    assert doc["listen"]["endpoints"] == ["tcp/127.0.0.1:0"]
    given = ZenohConfig(mode="peer", listen=("tcp/0.0.0.0:7447",)).to_zenoh()
    assert json.loads(str(given))["listen"]["endpoints"] == ["tcp/0.0.0.0:7447"]
    client = ZenohConfig(mode="client", connect=("tcp/127.0.0.1:7447",)).to_zenoh()
    assert "tcp/127.0.0.1:0" not in json.dumps(json.loads(str(client))["listen"])  # never listens
