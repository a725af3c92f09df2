"""The policy: normalizer + denoiser network + noise schedule behind two calls.

`compute_loss(batch)` is the paper's delayed-input DDPM loss (epsilon-MSE at a random step k,
Eqn. "ddpm-loss-goal-delay"), or plain action MSE for the `tf-rhc` baseline.
`sample(states, prev_actions, goals, noise)` maps raw histories to raw actions; the exported ONNX
graph is a trace of exactly this function, so export parity is parity with it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from trainer.config import ModelConfig
from trainer.model import DenoiserTransformer
from trainer.normalizer import PolicyNormalizer
from trainer.scheduler import add_noise, ddim_step, ddpm_step, make_schedule, sampling_timesteps

# Keys of a training batch (raw units), as produced by trainer.dataset.WindowSampler.
BATCH_KEYS: tuple[str, ...] = ("state", "prev_action", "goal", "action")
DEFAULT_DDIM_STEPS = 5  # DDIM steps when a DDPM-configured policy is sampled with DDIM


class DiffusionPolicy(nn.Module):
    """DiffuseLoco policy (also the TF-RHC baseline when `objective == "regression"`)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.config = cfg
        self.normalizer = PolicyNormalizer(cfg.state_dim, cfg.action_dim, cfg.goal_dim)
        self.network = DenoiserTransformer(cfg)
        self.schedule = make_schedule(cfg.train_steps)

    @property
    def is_diffusion(self) -> bool:
        return self.config.objective == "diffusion"

    def _condition(
        self, states: torch.Tensor, prev_actions: torch.Tensor, goals: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        n = self.normalizer
        io = torch.cat([n.state.normalize(states), n.action.normalize(prev_actions)], dim=-1)
        return io, n.goal.normalize(goals)  # (B, h, ds+da), (B, h, dg)

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Alias of `compute_loss`, so DistributedDataParallel can wrap the policy."""
        return self.compute_loss(batch)

    def compute_loss(
        self, batch: dict[str, torch.Tensor], generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """Scalar loss of a raw batch {state (B,h,ds), prev_action (B,h,da), goal (B,h,dg),
        action (B,n,da)}; `generator` fixes the diffusion noise and steps (validation)."""
        io, goals = self._condition(batch["state"], batch["prev_action"], batch["goal"])
        target = self.normalizer.action.normalize(batch["action"])  # (B, n, da)
        b = target.shape[0]
        if not self.is_diffusion:
            zeros = torch.zeros_like(target)
            t0 = torch.zeros(b, dtype=torch.long, device=target.device)
            return F.mse_loss(self.network(zeros, t0, io, goals), target)
        eps = torch.randn(target.shape, generator=generator, device=target.device)
        k = torch.randint(
            0, self.schedule.num_train_timesteps, (b,), generator=generator, device=target.device
        )
        noisy = add_noise(self.schedule, target, eps, k)
        out = self.network(noisy, k, io, goals)
        return F.mse_loss(out, target if self.config.prediction == "sample" else eps)

    def _as_epsilon(self, out: torch.Tensor, x: torch.Tensor, t: int) -> torch.Tensor:
        """The network output at step t as predicted noise (sample prediction is converted)."""
        if self.config.prediction == "epsilon":
            return out
        ab = float(self.schedule.alphas_cumprod[t])
        return (x - ab**0.5 * out) / (1.0 - ab) ** 0.5

    def sampling_steps(self, sampler: str | None = None, steps: int | None = None) -> int:
        """S, the noise input's step axis, for a sampler (default: the config's)."""
        sampler = sampler or self.config.sampler
        if sampler == "none" or not self.is_diffusion:
            return 1
        if sampler == "ddpm":
            return self.schedule.num_train_timesteps
        if steps:
            return steps
        return self.config.sampling_steps if self.config.sampler == "ddim" else DEFAULT_DDIM_STEPS

    def sample(
        self,
        states: torch.Tensor,
        prev_actions: torch.Tensor,
        goals: torch.Tensor,
        noise: torch.Tensor,
        *,
        sampler: str | None = None,
        steps: int | None = None,
    ) -> torch.Tensor:
        """Raw histories -> raw actions a_t .. a_{t+n-1}.

        states (B, h, ds): s_k for k = t-h .. t-1; prev_actions (B, h, da): a_{k-1};
        goals (B, h, dg): g_k; noise (B, S, n, da) standard normal, noise[:, 0] the initial
        sample and noise[:, j] the variance noise of step j (ignored by DDIM and regression).
        `sampler`/`steps` override the config's inference sampler ("ddpm", "ddim").
        Returns (B, n, da).
        """
        sampler = sampler or self.config.sampler
        num_steps = self.sampling_steps(sampler, steps)
        if noise.shape[1] != num_steps:
            raise ValueError(
                f"`noise` must have {num_steps} steps on axis 1. Got {noise.shape[1]}."
            )
        io, goal_n = self._condition(states, prev_actions, goals)
        net = self.network
        cond_kv = net.encode_condition(io, goal_n)  # once per call, reused by every step
        if not self.is_diffusion or sampler == "none":
            zeros = torch.zeros_like(noise[:, 0])
            t0 = torch.zeros(1, dtype=torch.long, device=noise.device)
            x = net.denoise(zeros, net.time_token(t0), cond_kv)
            return self.normalizer.action.unnormalize(x)

        timesteps = sampling_timesteps(self.schedule, sampler, num_steps)
        ratio = self.schedule.num_train_timesteps // num_steps
        x = noise[:, 0]  # (B, n, da) x_K
        for j, t in enumerate(timesteps):
            t_tensor = torch.full((1,), t, dtype=torch.long, device=noise.device)
            eps = self._as_epsilon(net.denoise(x, net.time_token(t_tensor), cond_kv), x, t)
            clip = self.config.clip_sample
            if sampler == "ddpm":
                step_noise = noise[:, j + 1] if j + 1 < num_steps else None
                x = ddpm_step(eps, t, x, step_noise, self.schedule, clip=clip)
            else:
                x = ddim_step(eps, t, t - ratio, x, self.schedule, clip=clip)
        return self.normalizer.action.unnormalize(x)
