"""The pure scheduler functions against diffusers' DDPM and DDIM schedulers."""

from __future__ import annotations

import pytest
import torch
from diffusers import DDIMScheduler, DDPMScheduler

from trainer.scheduler import (
    add_noise,
    ddim_step,
    ddim_timesteps,
    ddpm_step,
    ddpm_timesteps,
    make_schedule,
)

K = 10


def _ddpm() -> DDPMScheduler:
    return DDPMScheduler(
        num_train_timesteps=K,
        beta_schedule="squaredcos_cap_v2",
        clip_sample=True,
        prediction_type="epsilon",
        variance_type="fixed_small",
    )


def _ddim() -> DDIMScheduler:
    return DDIMScheduler(
        num_train_timesteps=K,
        beta_schedule="squaredcos_cap_v2",
        clip_sample=True,
        prediction_type="epsilon",
        set_alpha_to_one=True,
    )


def _fake_eps(x: torch.Tensor, t: int) -> torch.Tensor:
    # A deterministic stand-in for the network, large enough to exercise the x0 clip.
    return torch.tanh(1.5 * x + 0.1 * t) * 1.3


def test_schedule_matches_diffusers() -> None:
    ref, ours = _ddpm(), make_schedule(K)
    torch.testing.assert_close(ours.betas, ref.betas, atol=1e-7, rtol=0)
    torch.testing.assert_close(ours.alphas_cumprod, ref.alphas_cumprod, atol=1e-7, rtol=0)


def test_add_noise_matches_diffusers() -> None:
    ref, ours = _ddpm(), make_schedule(K)
    x0, eps = torch.randn(6, 4, 12), torch.randn(6, 4, 12)
    t = torch.arange(6) % K
    torch.testing.assert_close(
        add_noise(ours, x0, eps, t), ref.add_noise(x0, eps, t), atol=1e-6, rtol=0
    )


def test_ddpm_sampling_loop_matches_diffusers() -> None:
    ref, ours = _ddpm(), make_schedule(K)
    ref.set_timesteps(K)
    assert ref.timesteps.tolist() == ddpm_timesteps(ours)
    x_ref = x_ours = torch.randn(3, 4, 12)
    for t in ddpm_timesteps(ours):
        noise = torch.randn(3, 4, 12, generator=torch.Generator().manual_seed(100 + t))
        x_ref = ref.step(
            _fake_eps(x_ref, t), t, x_ref, generator=torch.Generator().manual_seed(100 + t)
        ).prev_sample
        x_ours = ddpm_step(_fake_eps(x_ours, t), t, x_ours, noise if t > 0 else None, ours)
        torch.testing.assert_close(x_ours, x_ref, atol=1e-6, rtol=0)


@pytest.mark.parametrize("steps", [2, 5, 10])
def test_ddim_sampling_loop_matches_diffusers(steps: int) -> None:
    ref, ours = _ddim(), make_schedule(K)
    ref.set_timesteps(steps)
    assert ref.timesteps.tolist() == ddim_timesteps(ours, steps)
    x_ref = x_ours = torch.randn(3, 4, 12)
    for t in ddim_timesteps(ours, steps):
        x_ref = ref.step(_fake_eps(x_ref, t), t, x_ref, eta=0.0).prev_sample
        x_ours = ddim_step(_fake_eps(x_ours, t), t, t - K // steps, x_ours, ours)
        torch.testing.assert_close(x_ours, x_ref, atol=1e-6, rtol=0)


def test_ddpm_step_requires_noise_above_zero() -> None:
    with pytest.raises(ValueError, match="noise"):
        ddpm_step(torch.zeros(1, 4, 12), 3, torch.zeros(1, 4, 12), None, make_schedule(K))
