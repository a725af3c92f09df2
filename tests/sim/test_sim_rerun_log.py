"""`--rerun`: a run logged for the Rerun viewer, read back from the .rrd file with Rerun's own
reader: the robot's bodies posed every tick, joints (targets and measured), velocities against the
goal, contacts, mode and latency."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.support.rerun import read_rrd, scalars

pytest.importorskip("rerun.chunk")  # the optional `rerun` extra


def test_eval_logs_each_trial(tmp_path: Path) -> None:
    from sim.evaluation.cli import evaluate
    from sim.evaluation.suites import SuiteGoal

    rrd = tmp_path / "eval.rrd"
    goal = SuiteGoal("walk", (0.5, 0.0, 0.27))
    evaluate("expert:trot", [goal], trials=2, duration=1.0, nominal=True, rerun=str(rrd))
    entities = read_rrd(rrd)
    ticks = 50
    for k in (0, 1):
        root = f"/walk/trial_{k}"
        targets = scalars(entities[f"{root}/joints/target"])
        assert targets.shape == (ticks, 12) and np.ptp(targets[:, 2]) > 0.05  # FR calf swings
        assert scalars(entities[f"{root}/joints/measured"]).shape == (ticks, 12)
        vx = scalars(entities[f"{root}/velocity/vx"])  # commanded, measured
        np.testing.assert_allclose(vx[:, 0], 0.5)
        assert vx[-10:, 1].mean() > 0.2  # it walks
        contacts = scalars(entities[f"{root}/contacts"])
        assert contacts.shape == (ticks, 4) and set(contacts[:, 0]) == {0.0, 1.0}  # lift and land
        assert set(scalars(entities[f"{root}/mode"])[:, 0]) == {0.0}  # policy
        # the trunk is posed every tick and moves forward; every geom of the MJCF is there once
        trunk = [
            b
            for b in entities[f"{root}/world/trunk"]
            if "Transform3D:translation" in b.schema.names
        ]
        rows = [row for b in trunk for row in b.column("Transform3D:translation").to_pylist()]
        xs = [row[0][0] for row in rows]  # one translation (x, y, z) per tick
        assert len(xs) == ticks and xs[-1] > xs[0] + 0.1
        geoms = [e for e in entities if e.startswith(f"{root}/world/") and "/geom_" in e]
        assert len(geoms) == 28


def test_rerun_target_must_be_given() -> None:
    from sim.rerun_log import RerunLog

    with pytest.raises(ValueError, match="target"):
        RerunLog("")
