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


def _push(h: ProprioHistory, k: int) -> None:
    """Token k: state and previous action filled with k (token 0 takes the stand action)."""
    h.push(np.full(30, float(k)), None if k == 0 else np.full(12, float(k)), np.full(3, float(k)))


def test_last_k_tokens_are_padded_with_token_zero_at_episode_start() -> None:
    h = ProprioHistory(8)
    for k in range(3):
        _push(h, k)
    states, actions, goals = h.arrays(5)
    assert states.shape == (5, 30) and actions.shape == (5, 12) and goals.shape == (5, 3)
    np.testing.assert_allclose(states[:, 0], [0, 0, 0, 1, 2])
    np.testing.assert_allclose(goals[:, 0], [0, 0, 0, 1, 2])
    np.testing.assert_allclose(actions[:3], np.tile(STAND_ACTION, (3, 1)), rtol=1e-6)
    np.testing.assert_allclose(actions[3:, 0], [1, 2])
    # the same tokens a buffer of capacity 5 holds: the trainer's and evaluator's padding rule
    five = ProprioHistory(5)
    for k in range(3):
        _push(five, k)
    for got, want in zip(h.arrays(5), five.arrays(), strict=True):
        np.testing.assert_array_equal(got, want)


def test_last_k_tokens_across_the_ring_wrap_around() -> None:
    h = ProprioHistory(4)
    for k in range(11):  # the write position has wrapped twice
        _push(h, k)
    np.testing.assert_allclose(h.arrays()[0][:, 0], [7, 8, 9, 10])
    np.testing.assert_allclose(h.arrays(4)[0][:, 0], [7, 8, 9, 10])
    np.testing.assert_allclose(h.arrays(3)[0][:, 0], [8, 9, 10])
    np.testing.assert_allclose(h.arrays(1)[1][:, 0], [10])
    states, _, _ = h.arrays(2)
    states[:] = -1.0  # a copy: the buffer is unchanged
    np.testing.assert_allclose(h.arrays(2)[0][:, 0], [9, 10])
    for bad in (0, 5):
        with pytest.raises(ValueError):
            h.arrays(bad)
