"""The geometry the control page draws: posing it from (base pose, joint angles) alone must put
every geom where MuJoCo puts it, so the page shows the simulated robot, not a look-alike."""

from __future__ import annotations

import mujoco
import numpy as np

from sim import constants as consts
from sim.robot_geometry import robot_geometry


def _quat_mat(q) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=np.float64))
    return m.reshape(3, 3)


def _axis_angle(axis, angle: float) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, dtype=np.float64), angle)
    return _quat_mat(q)


def _pose_geoms(geometry, base_pos, base_quat, joint_pos) -> list[tuple[np.ndarray, np.ndarray]]:
    """What the page's forward kinematics computes: each geom's world (position, rotation)."""
    frames: list[tuple[np.ndarray, np.ndarray]] = []
    for body in geometry["bodies"]:
        if body["parent"] < 0:
            p, r = np.asarray(base_pos), _quat_mat(base_quat)
        else:
            pp, pr = frames[body["parent"]]
            p, r = pp + pr @ np.asarray(body["pos"]), pr @ _quat_mat(body["quat"])
        if body["joint"] is not None:
            r = r @ _axis_angle(body["axis"], joint_pos[body["joint"]])
        frames.append((p, r))
    out = []
    for geom in geometry["geoms"]:
        bp, br = frames[geom["body"]]
        out.append((bp + br @ np.asarray(geom["pos"]), br @ _quat_mat(geom["quat"])))
    return out


def test_posed_geometry_matches_mujoco() -> None:
    geometry = robot_geometry()
    model = mujoco.MjModel.from_xml_path(str(consts.MODEL_XML))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    root = model.joint("root").qposadr[0]
    qadr = [model.joint(n).qposadr[0] for n in consts.JOINT_MJCF_NAMES]
    for _ in range(5):
        base_quat = rng.normal(size=4)
        base_quat /= np.linalg.norm(base_quat)
        base_pos = rng.uniform(-2, 2, size=3)
        joints = rng.uniform(-1.5, 1.5, size=12)
        data.qpos[root : root + 3], data.qpos[root + 3 : root + 7] = base_pos, base_quat
        data.qpos[qadr] = joints
        mujoco.mj_kinematics(model, data)
        posed = _pose_geoms(geometry, base_pos, base_quat, joints)
        robot = [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]  # all but the floor
        assert len(robot) == len(posed)
        for g, (p, r) in zip(robot, posed, strict=True):
            np.testing.assert_allclose(p, data.geom_xpos[g], atol=1e-5)
            np.testing.assert_allclose(r, data.geom_xmat[g].reshape(3, 3), atol=1e-5)


def test_geometry_is_primitives_with_four_feet() -> None:
    geometry = robot_geometry()
    assert geometry["joint_names"] == list(consts.JOINT_NAMES)
    assert {g["type"] for g in geometry["geoms"]} <= {"box", "sphere", "capsule", "cylinder"}
    feet = {g["foot"]: g["name"] for g in geometry["geoms"] if g["foot"] is not None}
    assert feet == dict(enumerate(consts.FOOT_GEOMS))
    assert sorted(b["joint"] for b in geometry["bodies"] if b["joint"] is not None) == list(
        range(12)
    )
