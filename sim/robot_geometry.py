"""The Go1's kinematic tree and primitive geoms as plain data, for drawing it elsewhere (the control
page poses it from telemetry). Read from the compiled MJCF, so MuJoCo itself resolves classes,
defaults and `fromto` capsules: what is drawn is what is simulated.

Layout (JSON-ready): `bodies` in parent-before-child order, each with its pose in the parent frame
(`pos`, `quat` wxyz) and the hinge it turns on (`joint`: index into JOINT_NAMES, `axis` in the body
frame) or none; the first body is the trunk, whose world pose is its free joint's (telemetry's
base position and quaternion) in place of its `pos`, `quat`.
`geoms` each name their body and give type, MuJoCo half-sizes, pose in the body frame and colour;
`foot` is the leg index (LEGS order, as in telemetry contacts) for the four feet.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sim import constants as consts

_GEOM_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
}


def _floats(values: np.ndarray) -> list[float]:
    return [round(float(v), 6) for v in values]


def robot_geometry(model_path: str | Path = consts.MODEL_XML) -> dict[str, Any]:
    """Bodies and geoms of the robot under the trunk (the floor and world are left out)."""
    model = mujoco.MjModel.from_xml_path(str(model_path))
    trunk = model.body(consts.TRUNK_BODY).id
    joint_index = {model.joint(n).id: i for i, n in enumerate(consts.JOINT_MJCF_NAMES)}
    index: dict[int, int] = {}
    bodies: list[dict[str, Any]] = []
    for b in range(model.nbody):
        if model.body_rootid[b] != trunk:
            continue
        hinges = [
            j
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        ]
        if len(hinges) > 1 or (hinges and hinges[0] not in joint_index):
            raise ValueError(f"body {model.body(b).name!r} must turn on at most one leg joint")
        index[b] = len(bodies)
        bodies.append(
            {
                "name": model.body(b).name,
                "parent": -1 if b == trunk else index[int(model.body_parentid[b])],
                "pos": _floats(model.body_pos[b]),
                "quat": _floats(model.body_quat[b]),
                "joint": joint_index[hinges[0]] if hinges else None,
                "axis": _floats(model.jnt_axis[hinges[0]]) if hinges else None,
            }
        )
    feet = {model.geom(n).id: leg for leg, n in enumerate(consts.FOOT_GEOMS)}
    geoms = [
        {
            "name": model.geom(g).name,
            "body": index[int(model.geom_bodyid[g])],
            "type": _GEOM_TYPES[int(model.geom_type[g])],
            "size": _floats(model.geom_size[g]),
            "pos": _floats(model.geom_pos[g]),
            "quat": _floats(model.geom_quat[g]),
            "rgba": _floats(model.geom_rgba[g]),
            "foot": feet.get(g),
        }
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in index
    ]
    return {"bodies": bodies, "geoms": geoms, "joint_names": list(consts.JOINT_NAMES)}
