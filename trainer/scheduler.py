"""The noise schedule and the DDPM / DDIM update rules as pure tensor functions.

They reproduce diffusers' `DDPMScheduler(beta_schedule="squaredcos_cap_v2", clip_sample=True,
prediction_type="epsilon", variance_type="fixed_small")` and `DDIMScheduler` (eta 0,
`set_alpha_to_one=True`, "leading" spacing), with the noise passed in explicitly so that a sampling
run is a deterministic function of its inputs and can be unrolled into one ONNX graph.
Timesteps are Python ints: the sampling loop is fixed at build time, so every coefficient is a
constant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class NoiseSchedule:
    """Per-timestep constants of a K-step schedule (float32, as diffusers keeps them)."""

    betas: torch.Tensor  # (K,)
    alphas: torch.Tensor  # (K,)
    alphas_cumprod: torch.Tensor  # (K,) alpha-bar

    @property
    def num_train_timesteps(self) -> int:
        return int(self.betas.shape[0])


def squaredcos_cap_v2_betas(num_train_timesteps: int, max_beta: float = 0.999) -> torch.Tensor:
    """Betas of the squared-cosine alpha-bar schedule (Nichol & Dhariwal 2021)."""

    def alpha_bar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    betas = [
        min(
            1 - alpha_bar((i + 1) / num_train_timesteps) / alpha_bar(i / num_train_timesteps),
            max_beta,
        )
        for i in range(num_train_timesteps)
    ]
    return torch.tensor(betas, dtype=torch.float32)


def make_schedule(num_train_timesteps: int) -> NoiseSchedule:
    betas = squaredcos_cap_v2_betas(num_train_timesteps)
    alphas = 1.0 - betas
    return NoiseSchedule(betas=betas, alphas=alphas, alphas_cumprod=torch.cumprod(alphas, dim=0))


def ddpm_timesteps(schedule: NoiseSchedule) -> list[int]:
    """DDPM runs every training timestep, K-1 down to 0 (paper: inference steps = K)."""
    return list(range(schedule.num_train_timesteps - 1, -1, -1))


def ddim_timesteps(schedule: NoiseSchedule, num_steps: int) -> list[int]:
    """diffusers' "leading" spacing: (0, r, 2r, ...) reversed with r = K // S."""
    k = schedule.num_train_timesteps
    if not 0 < num_steps <= k:
        raise ValueError(f"`num_steps` must lie in [1, {k}]. Got {num_steps}.")
    ratio = k // num_steps
    return [i * ratio for i in range(num_steps - 1, -1, -1)]


def sampling_timesteps(schedule: NoiseSchedule, sampler: str, num_steps: int) -> list[int]:
    if sampler == "ddpm":
        if num_steps != schedule.num_train_timesteps:
            raise ValueError(
                f"DDPM `num_steps` must equal {schedule.num_train_timesteps}. Got {num_steps}."
            )
        return ddpm_timesteps(schedule)
    if sampler == "ddim":
        return ddim_timesteps(schedule, num_steps)
    raise ValueError(f"`sampler` must be 'ddpm' or 'ddim'. Got {sampler!r}.")


def _alpha_bar(schedule: NoiseSchedule, t: int) -> float:
    # Python floats of the float32 constants: the graph embeds scalars, not gathers.
    return float(schedule.alphas_cumprod[t]) if t >= 0 else 1.0


def add_noise(
    schedule: NoiseSchedule, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor
) -> torch.Tensor:
    """Forward process q(x_t | x_0) for a batch of integer timesteps t (B,)."""
    ab = schedule.alphas_cumprod.to(x0.device)[t]  # (B,)
    ab = ab.reshape(-1, *([1] * (x0.ndim - 1)))
    return ab.sqrt() * x0 + (1.0 - ab).sqrt() * noise


def ddpm_step(
    model_out_eps: torch.Tensor,
    t: int,
    sample: torch.Tensor,
    noise: torch.Tensor | None,
    schedule: NoiseSchedule,
    prev_t: int | None = None,
    clip: float = 1.0,
) -> torch.Tensor:
    """One ancestral DDPM step x_t -> x_{t-1} with clipped x0 and the "fixed_small" variance.

    `noise` (same shape as `sample`) is the standard normal variance noise; it is ignored at t=0.
    """
    prev_t = t - 1 if prev_t is None else prev_t
    ab_t = _alpha_bar(schedule, t)
    ab_prev = _alpha_bar(schedule, prev_t)
    beta_prod_t = 1.0 - ab_t
    beta_prod_prev = 1.0 - ab_prev
    alpha_t = ab_t / ab_prev
    beta_t = 1.0 - alpha_t

    x0 = (sample - beta_prod_t**0.5 * model_out_eps) / ab_t**0.5
    x0 = x0.clamp(-clip, clip)
    x0_coeff = ab_prev**0.5 * beta_t / beta_prod_t
    sample_coeff = alpha_t**0.5 * beta_prod_prev / beta_prod_t
    prev = x0_coeff * x0 + sample_coeff * sample
    if t > 0:
        if noise is None:
            raise ValueError(f"`noise` is required for a DDPM step at t={t} > 0.")
        variance = max(beta_prod_prev / beta_prod_t * beta_t, 1e-20)
        prev = prev + variance**0.5 * noise
    return prev


def ddim_step(
    model_out_eps: torch.Tensor,
    t: int,
    prev_t: int,
    sample: torch.Tensor,
    schedule: NoiseSchedule,
    clip: float = 1.0,
) -> torch.Tensor:
    """One deterministic DDIM step (eta = 0) from t to prev_t (prev_t < 0: the final step)."""
    ab_t = _alpha_bar(schedule, t)
    ab_prev = _alpha_bar(schedule, prev_t)
    x0 = (sample - (1.0 - ab_t) ** 0.5 * model_out_eps) / ab_t**0.5
    x0 = x0.clamp(-clip, clip)
    return ab_prev**0.5 * x0 + (1.0 - ab_prev) ** 0.5 * model_out_eps
