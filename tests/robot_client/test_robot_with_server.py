"""The robot against the real server (in this process) with a small signature-correct checkpoint.

The checkpoint is a fake network (tests/server/onnx_models.py), so the robot falls often; these tests
check the plumbing: every tick after start-up gets a fresh plan, replies name the checkpoint, and a
goal set through the HTTP control surface reaches the robot's history.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from server.process import http_json
from tests.support import onnx_models


@pytest.fixture
def server(tmp_path, zenoh_endpoint):
    from server.config import ServerSettings
    from server.runner import start_server

    ckpt = onnx_models.build_checkpoint(tmp_path / "fake.onnx", history=4, horizon=4)
    settings = ServerSettings(
        checkpoint=str(ckpt),
        checkpoint_dir=tmp_path / "ckpts",
        insecure_local=True,
        http_port=0,
        zenoh_listen=zenoh_endpoint,
        warmup_runs=1,
    )
    with start_server(settings) as running:
        yield running


def test_lockstep_against_the_real_server(server, zenoh_endpoint) -> None:
    config = RobotClientConfig(
        robot_id="go1",
        zenoh=ZenohConfig(connect=(zenoh_endpoint,)),
        lockstep=True,
        history=4,
        startup_wait=5.0,
    )
    with RobotClient(config) as client:
        code, body = http_json(
            "PUT",
            f"{server.http_url}/robots/go1/goal",
            body={"vx": 0.3, "yaw_rate": 0.1, "height": 0.27},
        )
        assert code == 200, body
        deadline = time.monotonic() + 5.0
        while client.transport.goals.get() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        summary = client.run(ticks=40)
    assert not summary.errors, summary.errors
    assert all(r.mode == "policy" for r in summary.records if r.tick > 0)
    assert summary.checkpoint_ids == [server.context.registry.active.checkpoint_id]
    np.testing.assert_allclose(summary.records[-1].goal, [0.3, 0.1, 0.27], rtol=1e-6)


def test_wrong_history_length_is_an_error_reply_and_the_robot_stays_safe(
    server, zenoh_endpoint
) -> None:
    config = RobotClientConfig(
        robot_id="go1",
        zenoh=ZenohConfig(connect=(zenoh_endpoint,)),
        lockstep=True,
        history=8,  # the checkpoint wants 4
        startup_wait=5.0,
        reply_timeout=2.0,
    )
    with RobotClient(config) as client:
        summary = client.run(ticks=10)
    assert sum(summary.errors.values()) >= 9
    assert {r.mode for r in summary.records} == {"safe"}
    assert summary.falls == 0
