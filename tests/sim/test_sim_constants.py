"""The Go1 numbers (docs/architecture.md §3) are pinned in constants and in the MJCF."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from protocol.spaces import JOINT_NAMES
from sim import constants as consts


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(consts.MODEL_XML))


def test_constants_match_the_go1_facts() -> None:
    assert consts.JOINT_NAMES == JOINT_NAMES
    assert JOINT_NAMES[:3] == ("FR_hip", "FR_thigh", "FR_calf")
    assert consts.THIGH_LENGTH == consts.CALF_LENGTH == 0.213
    assert consts.HIP_OFFSETS["FR"] == (0.1881, -0.04675)
    assert consts.HIP_OFFSETS["RL"] == (-0.1881, 0.04675)
    assert consts.THIGH_Y_OFFSET == 0.08
    assert consts.FOOT_RADIUS == 0.023
    assert consts.TORQUE_LIMITS[:3] == (23.7, 23.7, 35.55)
    assert consts.JOINT_RANGES[:3] == ((-0.863, 0.863), (-0.686, 4.501), (-2.818, -0.888))
    assert consts.HOME_POSE[:3] == (0.0, 0.9, -1.8)
    assert pytest.approx(12.7, rel=0.05) == consts.TOTAL_MASS


def test_mjcf_joint_and_actuator_order(model: mujoco.MjModel) -> None:
    joints = [model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] != 0]
    assert joints == list(consts.JOINT_MJCF_NAMES)
    assert [model.actuator(i).name for i in range(model.nu)] == list(consts.ACTUATOR_NAMES)


def test_mjcf_numbers(model: mujoco.MjModel) -> None:
    assert model.opt.timestep == pytest.approx(0.002)
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert float(model.body_mass.sum()) == pytest.approx(12.7, rel=0.05)
    assert model.body_mass[model.body("trunk").id] == pytest.approx(5.204)
    for leg in consts.LEGS:
        hx, hy = consts.HIP_OFFSETS[leg]
        np.testing.assert_allclose(model.body(f"{leg}_hip").pos, [hx, hy, 0.0])
        side = consts.LEG_SIDE[leg]
        np.testing.assert_allclose(model.body(f"{leg}_thigh").pos, [0.0, side * 0.08, 0.0])
        np.testing.assert_allclose(model.body(f"{leg}_calf").pos, [0.0, 0.0, -0.213])
        np.testing.assert_allclose(model.site(f"{leg}_foot").pos, [0.0, 0.0, -0.213])
        foot = model.geom(f"{leg}_foot")
        assert foot.size[0] == pytest.approx(0.023)
        assert foot.friction[0] == pytest.approx(0.8)
    for name, limit, (lo, hi) in zip(
        consts.JOINT_MJCF_NAMES, consts.TORQUE_LIMITS, consts.JOINT_RANGES, strict=True
    ):
        np.testing.assert_allclose(model.joint(name).range, [lo, hi])
        act = model.actuator(name.removesuffix("_joint"))
        np.testing.assert_allclose(act.ctrlrange, [-limit, limit])
