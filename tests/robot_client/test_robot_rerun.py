"""`diffuseloco robot --rerun`: the control loop logs mode, latency, targets and pose per tick."""

from __future__ import annotations

import numpy as np
import pytest

from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from tests.support.rerun import read_rrd, scalars

pytest.importorskip("rerun")  # the optional `rerun` extra


def test_robot_run_is_logged(scripted_policy, zenoh_connector, tmp_path) -> None:
    scripted_policy()
    rrd = tmp_path / "robot.rrd"
    config = RobotClientConfig(
        robot_id="go1", zenoh=zenoh_connector, startup_wait=5.0, lockstep=True, rerun=str(rrd)
    )
    with RobotClient(config) as client:
        summary = client.run(ticks=30)
    entities = read_rrd(rrd)
    modes = scalars(entities["/go1/mode"])[:, 0]
    assert len(modes) == 30 and modes[0] == 2.0 and set(modes[1:]) == {0.0}  # safe, then policy
    latency = scalars(entities["/go1/latency_ms"])
    assert len(latency) >= 29 and (latency > 0).all()
    targets = scalars(entities["/go1/joints/target"])
    np.testing.assert_allclose(targets, [r.action for r in summary.records], rtol=1e-6)
    assert scalars(entities["/go1/contacts"]).shape == (30, 4)
    assert "/go1/world/trunk/FL_hip/FL_thigh/FL_calf" in entities
