from __future__ import annotations

import numpy as np
import pytest

from sim.env import STAND_ACTION
from sim.history import ProprioHistory


def test_padding_repeats_token_zero_with_stand_action() -> None:
    h = ProprioHistory(4)
    h.push(np.full(30, 7.0), None, np.array([0.5, 0.0, 0.27]))
    states, actions, goals = h.arrays()
    assert states.shape == (4, 30) and actions.shape == (4, 12) and goals.shape == (4, 3)
    np.testing.assert_allclose(states, 7.0)
    np.testing.assert_allclose(actions, np.tile(STAND_ACTION, (4, 1)), rtol=1e-6)


def test_ring_buffer_order_oldest_first() -> None:
    h = ProprioHistory(3)
    h.push(np.full(30, 0.0), None, np.zeros(3))
    h.push(np.full(30, 1.0), np.full(12, 1.0), np.zeros(3))
    states, actions, _ = h.arrays()
    np.testing.assert_allclose(states[:, 0], [0, 0, 1])
    for k in (2, 3, 4):
        h.push(np.full(30, float(k)), np.full(12, float(k)), np.zeros(3))
    states, actions, _ = h.arrays()
    np.testing.assert_allclose(states[:, 0], [2, 3, 4])
    np.testing.assert_allclose(actions[:, 0], [2, 3, 4])
    h.reset()
    with pytest.raises(RuntimeError):
        h.arrays()
