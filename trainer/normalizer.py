"""Min-max normalization to [-1, 1] per dimension, with the statistics stored as module buffers.

The buffers travel with the weights into `last.pt` and into the exported ONNX graph, so the server
never refits anything. A constant dimension (range below `eps`) maps to 0 with unit scale.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn


class LinearNormalizer(nn.Module):
    """y = x * scale + offset, fitted so that [min, max] maps onto [-1, 1]."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.register_buffer("scale", torch.ones(dim))
        self.register_buffer("offset", torch.zeros(dim))
        self.register_buffer("data_min", torch.full((dim,), -1.0))
        self.register_buffer("data_max", torch.full((dim,), 1.0))

    @property
    def dim(self) -> int:
        return int(self.scale.shape[0])

    def fit(
        self, data: np.ndarray | torch.Tensor, eps: float = 1e-4, quantile: float = 0.0
    ) -> LinearNormalizer:
        """Fit to an (N, dim) array of raw values; returns self.

        `quantile` q > 0 maps the [q, 1 - q] quantiles (not the extremes) onto [-1, 1]: rare
        spikes then no longer set the span of a whole dimension."""
        if not 0.0 <= quantile < 0.5:
            raise ValueError(f"`quantile` must lie in [0, 0.5). Got {quantile!r}.")
        x = np.asarray(data, dtype=np.float64).reshape(-1, self.dim)
        if x.shape[0] == 0:
            raise ValueError("`data` must hold at least one row to fit a normalizer.")
        lo, hi = np.quantile(x, [quantile, 1.0 - quantile], axis=0)
        self.set_range(lo, hi, eps=eps)
        return self

    def set_range(
        self, lo: torch.Tensor | np.ndarray, hi: torch.Tensor | np.ndarray, eps: float = 1e-4
    ) -> None:
        lo = torch.as_tensor(np.asarray(lo), dtype=torch.float64).reshape(self.dim)
        hi = torch.as_tensor(np.asarray(hi), dtype=torch.float64).reshape(self.dim)
        if bool((hi < lo).any()):
            raise ValueError("`hi` must be >= `lo` in every dimension.")
        span = hi - lo
        constant = span < eps
        scale = torch.where(constant, torch.ones_like(span), 2.0 / span.clamp_min(eps))
        offset = torch.where(constant, -(lo + hi) / 2.0, -1.0 - lo * scale)
        self.scale.copy_(scale.float())
        self.offset.copy_(offset.float())
        self.data_min.copy_(lo.float())
        self.data_max.copy_(hi.float())

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.scale + self.offset

    def unnormalize(self, y: torch.Tensor) -> torch.Tensor:
        return (y - self.offset) / self.scale

    def stats(self) -> dict[str, list[float]]:
        return {k: getattr(self, k).tolist() for k in ("scale", "offset", "data_min", "data_max")}


class PolicyNormalizer(nn.Module):
    """One normalizer per field: states, actions (targets and previous actions) and goals."""

    def __init__(self, state_dim: int, action_dim: int, goal_dim: int) -> None:
        super().__init__()
        self.state = LinearNormalizer(state_dim)
        self.action = LinearNormalizer(action_dim)
        self.goal = LinearNormalizer(goal_dim)

    def fit(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        goals: np.ndarray,
        action_quantile: float = 0.0,
    ) -> PolicyNormalizer:
        self.state.fit(states)
        self.action.fit(actions, quantile=action_quantile)
        self.goal.fit(goals)
        return self

    def stats(self) -> dict[str, Any]:
        return {
            "state": self.state.stats(),
            "action": self.action.stats(),
            "goal": self.goal.stats(),
        }
