"""The denoiser network: independent layer init, shapes, cached memory K/V, causal masks."""

from __future__ import annotations

import pytest
import torch

from trainer.config import get_config
from trainer.model import DenoiserTransformer


@pytest.fixture
def net() -> DenoiserTransformer:
    torch.manual_seed(0)
    return DenoiserTransformer(get_config("tiny").model).eval()


def _inputs(batch: int = 3) -> tuple[torch.Tensor, ...]:
    return (
        torch.randn(batch, 4, 12),
        torch.randint(0, 10, (batch,)),
        torch.randn(batch, 8, 42),
        torch.randn(batch, 8, 3),
    )


def test_decoder_layers_are_not_identical_after_init(net: DenoiserTransformer) -> None:
    first = net.layers[0].state_dict()
    for layer in net.layers[1:]:
        for name, value in layer.state_dict().items():
            if name.endswith("weight") and value.ndim == 2:
                assert not torch.equal(value, first[name]), name


def test_output_shape_and_finite(net: DenoiserTransformer) -> None:
    out = net(*_inputs())
    assert out.shape == (3, 4, 12) and torch.isfinite(out).all()


def test_cached_memory_path_equals_forward(net: DenoiserTransformer) -> None:
    x, _, io, goals = _inputs()
    t = torch.full((3,), 7)
    cache = net.encode_condition(io, goals)
    torch.testing.assert_close(net.denoise(x, net.time_token(t[:1]), cache), net(x, t, io, goals))


def test_action_self_attention_is_causal(net: DenoiserTransformer) -> None:
    x, t, io, goals = _inputs()
    y = x.clone()
    y[:, -1] += 5.0  # perturb only the last action token
    a, b = net(x, t, io, goals), net(y, t, io, goals)
    torch.testing.assert_close(a[:, :-1], b[:, :-1])
    assert not torch.allclose(a[:, -1], b[:, -1])


def test_memory_is_fully_visible_with_delayed_inputs() -> None:
    # Every history token (k <= t-1) precedes every predicted action (>= t).
    assert DenoiserTransformer.memory_visibility(8, 4).all()


def test_goal_tokens_condition_the_output(net: DenoiserTransformer) -> None:
    x, t, io, goals = _inputs()
    assert not torch.allclose(net(x, t, io, goals), net(x, t, io, goals + 1.0))
