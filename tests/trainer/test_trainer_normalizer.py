"""Min-max normalizer: range mapping, round trip, constant dimensions, statistics as buffers."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from trainer.normalizer import LinearNormalizer, PolicyNormalizer


def test_maps_range_to_unit_interval_and_round_trips() -> None:
    data = np.random.default_rng(0).normal(size=(500, 5)) * [1, 10, 0.1, 3, 100] + [0, 5, -2, 1, 0]
    norm = LinearNormalizer(5).fit(data)
    x = torch.as_tensor(data, dtype=torch.float32)
    y = norm.normalize(x)
    torch.testing.assert_close(y.min(0).values, -torch.ones(5), atol=1e-5, rtol=0)
    torch.testing.assert_close(y.max(0).values, torch.ones(5), atol=1e-5, rtol=0)
    torch.testing.assert_close(norm.unnormalize(y), x, atol=1e-4, rtol=1e-5)


def test_constant_dimension_maps_to_zero_without_blowing_up() -> None:
    data = np.stack([np.linspace(-1, 3, 50), np.full(50, 7.5)], axis=1)
    norm = LinearNormalizer(2).fit(data)
    y = norm.normalize(torch.tensor([[1.0, 7.5], [1.0, 8.5]]))
    assert torch.isfinite(y).all()
    assert y[0, 1] == 0.0 and y[1, 1] == pytest.approx(1.0)
    torch.testing.assert_close(norm.unnormalize(y), torch.tensor([[1.0, 7.5], [1.0, 8.5]]))


def test_statistics_travel_in_the_state_dict() -> None:
    rng = np.random.default_rng(1)
    a = PolicyNormalizer(30, 12, 3).fit(
        rng.normal(size=(64, 30)), rng.normal(size=(64, 12)), rng.normal(size=(64, 3))
    )
    b = PolicyNormalizer(30, 12, 3)
    b.load_state_dict(a.state_dict())
    x = torch.randn(4, 12)
    torch.testing.assert_close(b.action.normalize(x), a.action.normalize(x))
    assert {"state.scale", "action.offset", "goal.data_max"} <= set(a.state_dict())


def test_fit_rejects_empty_data() -> None:
    with pytest.raises(ValueError, match="at least one row"):
        LinearNormalizer(3).fit(np.zeros((0, 3)))


def test_quantile_fit_ignores_rare_spikes() -> None:
    data = np.zeros((1000, 1))
    data[:, 0] = np.linspace(-1.0, 1.0, 1000)
    data[0, 0], data[-1, 0] = -10.0, 10.0  # two spikes
    full = LinearNormalizer(1).fit(data)
    robust = LinearNormalizer(1).fit(data, quantile=0.01)
    assert float(full.data_max[0]) == 10.0
    assert float(robust.data_max[0]) == pytest.approx(0.98, abs=0.01)
    with pytest.raises(ValueError, match="quantile"):
        LinearNormalizer(1).fit(data, quantile=0.5)
