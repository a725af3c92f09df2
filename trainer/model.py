"""The DiffuseLoco denoiser: an encoder-decoder transformer over noisy action tokens.

Paper appendix "Architecture", anchored on diffusion_policy's `TransformerForDiffusion` with
separate goal conditioning (as in the authors' fork):

- I/O token k = MLP([s_k, a_{k-1}]) for k = t-h .. t-1, goal token k = MLP(g_k) (two separate
  2-layer MLP encoders), a diffusion-timestep token MLP(sinusoid(k)); learned position embeddings;
  memory = [timestep token, I/O tokens, goal tokens].
- n action tokens (noisy a_t .. a_{t+n-1}) go through M pre-norm decoder layers: causal
  self-attention over the action tokens, then cross-attention to the memory.
- The causal memory mask of diffusion_policy (an action token sees only condition tokens no later
  than itself) is applied to the I/O and to the goal tokens separately. With delayed inputs every
  history token (<= t-1) precedes every predicted action (>= t), so the mask is all-visible and the
  network skips it; it is kept explicit in `memory_mask` for a future non-delayed layout.

Attention is written out (no `nn.MultiheadAttention`) so that the K/V projection of the memory can
be computed once per sampling call and reused by every denoising step: the I/O and goal tokens do
not depend on the diffusion step, and the timestep token is a constant per unrolled step. Each
decoder layer is constructed (and therefore initialized) on its own: `nn.TransformerDecoder`
deep-copies one layer, which makes all layers identical at init and lets the ONNX exporter merge
them. The network knows nothing of normalization: inputs and outputs are in normalized units.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from trainer.config import ModelConfig

# Per layer: memory keys and values, each (B, H, S_mem, d_head).
LayerKV = tuple[torch.Tensor, torch.Tensor]


class SinusoidalPosEmb(nn.Module):
    """Transformer-style sinusoidal embedding of a (B,) integer diffusion step."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim = dim

    def forward(self, t: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        freq = torch.exp(
            torch.arange(half, device=t.device, dtype=torch.float32)
            * (-math.log(10000.0) / (half - 1))
        )
        arg = t.float()[:, None] * freq[None, :]  # (B, d/2)
        return torch.cat([arg.sin(), arg.cos()], dim=-1)  # (B, d)


def _mlp(d_in: int, d_hidden: int, d_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, d_hidden), nn.Mish(), nn.Linear(d_hidden, d_out))


class Attention(nn.Module):
    """Multi-head attention with a separable K/V projection (so memory K/V can be cached)."""

    def __init__(self, d_model: int, n_heads: int, dropout: float) -> None:
        super().__init__()
        self.n_heads = n_heads
        self.d_head = d_model // n_heads
        self.q_proj = nn.Linear(d_model, d_model)
        self.kv_proj = nn.Linear(d_model, 2 * d_model)
        self.out_proj = nn.Linear(d_model, d_model)
        self.dropout = dropout

    def project_kv(self, x: torch.Tensor) -> LayerKV:
        s = x.shape[1]
        kv = self.kv_proj(x).reshape(-1, s, 2, self.n_heads, self.d_head)  # (B, S, 2, H, dh)
        kv = kv.permute(2, 0, 3, 1, 4)  # (2, B, H, S, dh)
        return kv[0], kv[1]

    def forward(
        self, x: torch.Tensor, k: torch.Tensor, v: torch.Tensor, mask: torch.Tensor | None = None
    ) -> torch.Tensor:
        t = x.shape[1]
        q = (
            self.q_proj(x).reshape(-1, t, self.n_heads, self.d_head).transpose(1, 2)
        )  # (B, H, T, dh)
        att = (q @ k.transpose(-2, -1)) * (1.0 / math.sqrt(self.d_head))  # (B, H, T, S)
        if mask is not None:
            att = att + mask
        att = att.softmax(dim=-1)
        att = F.dropout(att, p=self.dropout, training=self.training)
        y = (att @ v).transpose(1, 2).reshape(-1, t, self.n_heads * self.d_head)  # (B, T, d)
        return self.out_proj(y)


class DecoderLayer(nn.Module):
    """Pre-norm decoder layer: causal self-attention, cross-attention to memory, GELU MLP."""

    def __init__(self, d_model: int, n_heads: int, ffn_dim: int, dropout: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(d_model)
        self.self_attn = Attention(d_model, n_heads, dropout)
        self.norm2 = nn.LayerNorm(d_model)
        self.cross_attn = Attention(d_model, n_heads, dropout)
        self.norm3 = nn.LayerNorm(d_model)
        self.ffn = nn.Sequential(
            nn.Linear(d_model, ffn_dim),
            nn.GELU(),
            nn.Dropout(dropout),
            nn.Linear(ffn_dim, d_model),
        )
        self.dropout = nn.Dropout(dropout)

    def forward(
        self,
        x: torch.Tensor,
        mem_kv: LayerKV,
        self_mask: torch.Tensor | None,
        mem_mask: torch.Tensor | None,
    ) -> torch.Tensor:
        h = self.norm1(x)
        k, v = self.self_attn.project_kv(h)
        x = x + self.dropout(self.self_attn(h, k, v, self_mask))  # (B, n, d)
        x = x + self.dropout(self.cross_attn(self.norm2(x), mem_kv[0], mem_kv[1], mem_mask))
        return x + self.dropout(self.ffn(self.norm3(x)))


class DenoiserTransformer(nn.Module):
    """epsilon_theta(a^k_{t:t+n}, [s, a_prev]_{t-h:t}, g_{t-h:t}, k) in normalized units."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        h, n = cfg.history, cfg.horizon
        self.io_encoder = _mlp(cfg.state_dim + cfg.action_dim, d, d)
        self.goal_encoder = _mlp(cfg.goal_dim, d, d)
        self.time_sinusoid = SinusoidalPosEmb(d)
        self.time_encoder = _mlp(d, 4 * d, d)
        self.cond_pos_emb = nn.Parameter(torch.zeros(1, 1 + 2 * h, d))
        self.action_emb = nn.Linear(cfg.action_dim, d)
        self.action_pos_emb = nn.Parameter(torch.zeros(1, n, d))
        self.emb_dropout = nn.Dropout(cfg.emb_dropout)
        ffn_dim = cfg.ffn_mult * d
        # One constructor call per layer: independent initial weights (see module docstring).
        self.layers = nn.ModuleList(
            [DecoderLayer(d, cfg.n_heads, ffn_dim, cfg.attn_dropout) for _ in range(cfg.n_layers)]
        )
        self.norm_out = nn.LayerNorm(d)
        self.head = nn.Linear(d, cfg.action_dim)

        causal = torch.tril(torch.ones(n, n, dtype=torch.bool))
        self.register_buffer("self_mask", _additive(causal), persistent=False)
        visible = self.memory_visibility(h, n)
        self.register_buffer(
            "memory_mask", None if bool(visible.all()) else _additive(visible), persistent=False
        )
        self.apply(_init_weights)
        nn.init.normal_(self.cond_pos_emb, std=0.02)
        nn.init.normal_(self.action_pos_emb, std=0.02)

    @staticmethod
    def memory_visibility(history: int, horizon: int) -> torch.Tensor:
        """(n, 1+2h) bool: action a_{t+i} may attend to memory tokens timed no later than t+i-1."""
        action_time = torch.arange(horizon)[:, None]  # t + i, relative to t
        hist_time = torch.arange(-history, 0)[None, :]  # k = t-h .. t-1
        hist = hist_time <= action_time - 1  # delayed input: token k is known before t+i
        time_tok = torch.ones(horizon, 1, dtype=torch.bool)
        return torch.cat([time_tok, hist, hist], dim=1)

    # --- condition (memory) ---------------------------------------------------------------
    def time_token(self, timesteps: torch.Tensor) -> torch.Tensor:
        """(B,) or (1,) integer steps -> (B, 1, d) memory token with its position embedding."""
        emb = self.time_encoder(self.time_sinusoid(timesteps))  # (B, d)
        return self.emb_dropout(emb[:, None, :] + self.cond_pos_emb[:, :1])

    def encode_condition(self, io_tokens: torch.Tensor, goals: torch.Tensor) -> list[LayerKV]:
        """Per-layer cross-attention K/V of the I/O and goal memory; once per sampling call.

        io_tokens (B, h, ds+da) = [s_k, a_{k-1}] normalized; goals (B, h, dg) normalized.
        """
        h = self.cfg.history
        io = self.io_encoder(io_tokens) + self.cond_pos_emb[:, 1 : 1 + h]  # (B, h, d)
        goal = self.goal_encoder(goals) + self.cond_pos_emb[:, 1 + h :]  # (B, h, d)
        memory = self.emb_dropout(torch.cat([io, goal], dim=1))  # (B, 2h, d)
        return [layer.cross_attn.project_kv(memory) for layer in self.layers]

    # --- denoising ------------------------------------------------------------------------
    def denoise(
        self, sample: torch.Tensor, time_tok: torch.Tensor, cond_kv: list[LayerKV]
    ) -> torch.Tensor:
        """One network evaluation: sample (B, n, da), time_tok (B or 1, 1, d) -> (B, n, da)."""
        x = self.emb_dropout(self.action_emb(sample) + self.action_pos_emb)  # (B, n, d)
        batch = cond_kv[0][0].shape[0]
        for layer, (k_c, v_c) in zip(self.layers, cond_kv, strict=True):
            k_t, v_t = layer.cross_attn.project_kv(time_tok)  # (B or 1, H, 1, dh)
            k = torch.cat([k_t.expand(batch, -1, -1, -1), k_c], dim=2)  # (B, H, 1+2h, dh)
            v = torch.cat([v_t.expand(batch, -1, -1, -1), v_c], dim=2)
            x = layer(x, (k, v), self.self_mask, self.memory_mask)
        return self.head(self.norm_out(x))

    def forward(
        self,
        sample: torch.Tensor,
        timesteps: torch.Tensor,
        io_tokens: torch.Tensor,
        goals: torch.Tensor,
    ) -> torch.Tensor:
        """Training-time call: sample (B, n, da), timesteps (B,) -> predicted noise (B, n, da)."""
        return self.denoise(
            sample, self.time_token(timesteps), self.encode_condition(io_tokens, goals)
        )


def _additive(visible: torch.Tensor) -> torch.Tensor:
    return torch.zeros(visible.shape).masked_fill(~visible, float("-inf"))


def _init_weights(module: nn.Module) -> None:
    if isinstance(module, nn.Linear):
        nn.init.normal_(module.weight, mean=0.0, std=0.02)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, nn.LayerNorm):
        nn.init.ones_(module.weight)
        nn.init.zeros_(module.bias)


def optim_groups(model: nn.Module, weight_decay: float) -> list[dict]:
    """AdamW groups: decay Linear weights only (biases, norms and embeddings stay undecayed)."""
    decay, no_decay = [], []
    for module in model.modules():
        for name, p in module.named_parameters(recurse=False):
            (decay if isinstance(module, nn.Linear) and name == "weight" else no_decay).append(p)
    return [
        {"params": decay, "weight_decay": weight_decay},
        {"params": no_decay, "weight_decay": 0.0},
    ]
