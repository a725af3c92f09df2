"""The Go1's facts have one home: the simulator, the robot's safety layer and the codec read it."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from protocol import go1
from protocol.codec import decode, encode
from protocol.errors import ErrorCode, ProtocolError
from protocol.messages import Goal
from protocol.spaces import GOAL_FIELDS, NUM_JOINTS, STATE_DIM, STATE_LAYOUT, state_slice


def test_goal_tables_are_keyed_by_goal_fields_in_order() -> None:
    for table in (go1.GOAL_SANITY_LIMITS, go1.FALLBACK_GOAL_RANGES, go1.DEFAULT_GOAL):
        assert tuple(table) == GOAL_FIELDS
    for name, (lo, hi) in go1.FALLBACK_GOAL_RANGES.items():
        sane_lo, sane_hi = go1.GOAL_SANITY_LIMITS[name]
        assert sane_lo <= lo <= go1.DEFAULT_GOAL[name] <= hi <= sane_hi, name
    assert len(go1.HOME_POSE) == len(go1.JOINT_RANGES) == len(go1.TORQUE_LIMITS) == NUM_JOINTS


def test_simulator_and_robot_read_the_one_home() -> None:
    from robot_client.config import DEFAULT_GOAL
    from sim import constants as consts
    from sim.stand_hold import joint_limits

    for name in ("HOME_POSE", "HOME_TRUNK_HEIGHT", "JOINT_RANGES", "TORQUE_LIMITS", "KP_NOMINAL"):
        assert getattr(consts, name) is getattr(go1, name), name
    low, high = joint_limits()
    np.testing.assert_array_equal(np.stack([low, high], axis=1), go1.JOINT_RANGES)
    assert tuple(go1.DEFAULT_GOAL[f] for f in GOAL_FIELDS) == DEFAULT_GOAL


def _goal_bytes(**fields: float) -> bytes:
    body = msgpack.unpackb(encode(Goal("go1", 0.1, 0.0, 0.27)), raw=False)
    return msgpack.packb({**body, **fields}, use_bin_type=True)


@pytest.mark.parametrize("name", GOAL_FIELDS)
def test_codec_goal_limits_are_the_wire_limits(name: str) -> None:
    lo, hi = go1.GOAL_SANITY_LIMITS[name]
    for value in (lo, hi):
        assert getattr(decode(_goal_bytes(**{name: value}), Goal), name) == value
    for value in (lo - 0.01, hi + 0.01):
        with pytest.raises(ProtocolError) as info:
            decode(_goal_bytes(**{name: value}), Goal)
        assert info.value.code == ErrorCode.OUT_OF_RANGE


def test_state_slices_tile_the_state_in_layout_order() -> None:
    slices = [state_slice(name) for name, _ in STATE_LAYOUT]
    assert slices[0].start == 0 and slices[-1].stop == STATE_DIM
    assert all(a.stop == b.start for a, b in zip(slices[:-1], slices[1:], strict=True))
    assert state_slice("base_ang_vel") == slice(27, 30)
    with pytest.raises(ValueError, match="name"):
        state_slice("base_lin_vel")  # not measured: the state is proprioception only
