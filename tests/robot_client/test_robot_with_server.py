"""The robot against the real server (in this process) with small checkpoints.

The checkpoints are fake networks (tests/support/onnx_models.py) or untrained exported policies, so
the robot falls often; these tests check the plumbing: every tick after start-up gets a fresh plan,
replies name the checkpoint, a goal set through the HTTP control surface reaches the robot's
history, and the robot follows the active checkpoint's history length h, also across a swap.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import numpy as np
import pytest

from protocol.errors import ErrorCode
from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from server.process import http_json
from tests.support import onnx_models
from tests.support.servers import TOKEN, server_settings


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


def _lockstep_config(zenoh_endpoint: str, history: int) -> RobotClientConfig:
    """Robot `go1` in lockstep on the test's endpoint, starting with `history` tokens a request."""
    return RobotClientConfig(
        robot_id="go1",
        zenoh=ZenohConfig(connect=(zenoh_endpoint,)),
        lockstep=True,
        history=history,
        startup_wait=5.0,
        reply_timeout=2.0,
        stand_after=0.0,  # the plans under the stop goal, not the robot's stand hold
    )


def test_lockstep_against_the_real_server(server, zenoh_endpoint) -> None:
    config = _lockstep_config(zenoh_endpoint, history=4)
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


def test_the_history_setting_only_starts_the_robot_off(server, zenoh_endpoint) -> None:
    """A robot set to h=8 against an h=4 checkpoint learns h=4 from the checkpoint's info before
    its first request goes out, and walks on policy from tick 1."""
    config = _lockstep_config(zenoh_endpoint, history=8)  # the checkpoint wants 4
    with RobotClient(config) as client:
        deadline = time.monotonic() + 5.0
        while client.transport.checkpoint_history.get() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        summary = client.run(ticks=10)
        assert client.request_history == 4
    assert not summary.errors, summary.errors
    assert all(r.mode == "policy" for r in summary.records if r.tick > 0)


def _export_tiny(path: Path, history: int) -> Path:
    """A real exported (untrained) `tiny` DDPM policy whose window is `history` tokens."""
    from trainer.config import get_config
    from trainer.export import export_policy, random_policy

    cfg = get_config("tiny")
    cfg.model = dataclasses.replace(cfg.model, history=history)
    return export_policy(random_policy(cfg, seed=history), path, config=cfg)


def test_robot_follows_a_swap_to_a_checkpoint_with_another_history(
    tmp_path, zenoh_endpoint, caplog
) -> None:
    """Swapping the active checkpoint from h=8 to h=4 through the control surface: within a few
    ticks the robot's requests carry 4 tokens and it gets plans from the new checkpoint; the only
    error replies on the way are the MODEL_MISMATCH ones that told it (no malformed request)."""
    from server.runner import start_server

    ckpt_dir = tmp_path / "ckpts"
    ckpt_dir.mkdir()
    _export_tiny(ckpt_dir / "a.onnx", history=8)
    _export_tiny(ckpt_dir / "b.onnx", history=4)
    settings = server_settings(ckpt_dir, zenoh_endpoint, server_id="srv-h")
    config = _lockstep_config(zenoh_endpoint, history=8)
    with start_server(settings) as running, RobotClient(config) as client:
        registry = running.context.registry
        old_id = registry.active.checkpoint_id
        before = client.run(ticks=20)
        assert not before.errors, before.errors
        assert before.checkpoint_ids == [old_id]

        code, body = http_json(
            "POST", f"{running.http_url}/checkpoints/b.onnx/activate", token=TOKEN
        )
        assert code == 200, body
        new_id = registry.active.checkpoint_id
        assert new_id != old_id
        with caplog.at_level(logging.INFO, logger="robot_client.loop"):
            after = client.run(ticks=40)

    assert set(after.errors) <= {ErrorCode.MODEL_MISMATCH.value}, after.errors
    assert sum(after.errors.values()) <= 5, after.errors
    assert after.checkpoint_ids == [new_id]
    first_plan = next(r.index for r in after.records if r.mode == "policy")
    assert first_plan <= 6, [r.mode for r in after.records[:10]]
    assert all(r.mode == "policy" for r in after.records[first_plan:] if r.tick > 0)
    assert f"active checkpoint {new_id} has h=4; requests now carry 4 tokens" in caplog.text
    assert client.request_history == 4
