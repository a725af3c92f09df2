"""The fused inference graph: `DiffusionPolicy.sample` written directly as ONNX, few nodes per step.

The traced export (`torch.onnx.export` of the sampling loop) is ≈ 2,900 nodes for `walk` even after
ORT's own graph optimizations (reshapes, transposes, shape arithmetic, masks, separate bias adds,
constant timestep-token projections). At batch 1 that dispatch cost sits on top of the one cost
that cannot go away, streaming every weight once per denoising step. This module builds the same
function from the policy's weights:

- everything that does not depend on the inputs is computed here, once, in float32: each step's
  timestep token and its per-layer cross-attention K/V, the input normalizers (folded into the
  encoders' first layer), the output un-normalization, action-embedding bias + position
  embedding, the 1/sqrt(d_head) attention scale (folded into the query projections) and the
  sampler's coefficients;
- the memory K/V of every layer is projected by one MatMul per call and cut by one `Split` into
  each layer's (B, H, 2h, dh) key and value, shared by all steps; the step's timestep-token key
  and value join them inside the attention kernel (`MultiHeadAttention`'s past-key inputs, or a
  separate score column), so nothing is replicated per step;
- tokens travel as a 2-D (B·n, d) matrix, so every linear layer is one `Gemm` with its bias;
  attention is ORT's contrib `Attention` (causal self-attention with its QKV projection) and
  `MultiHeadAttention`, or batched MatMul + Softmax (`FusionOptions`); broadcast Mul + ReduceSum
  and per-robot block-diagonal (all heads in one MatMul) attention were tried and were no faster
  at batch 1, 8, 32 or 64;
  residual + LayerNorm is `Add` + `LayerNormalization` (the contrib `SkipLayerNormalization`
  measured slower on one core).

Measured on one core (bench/inference.py): the default form is the fastest at batch 1; at
batch 32 the MatMul self-attention is a few per cent faster (the contrib kernels loop over
(robot, head) pairs).

Two more exact attention forms were built for batching and measured against the default on the
shipped DDPM's architecture in one run each (06:55 UTC, quiet; batch 1 / batch 32 per robot):
default 1.09 / 0.579 ms; "wide" (every (query, key) product in one broadcast `Mul`, heads summed
by one `MatMul` with a (d, H) indicator, `ReduceSum` over keys; no per-pair loop at all)
1.49 / 0.669 ms, and 1.26 / 0.547 ms with it for self-attention only; "folded" cross-attention
(q and output projections folded per call into each robot's memory keys and values, all heads in
one per-robot MatMul) 1.10 / 0.624 ms (default in that run 1.02 / 0.602). Neither ships: at 4
query rows every ONNX Runtime kernel here, looped or broadcast, costs about 1 µs per robot per
node, which is what batch 32 pays; removing the (robot, head) loop only moves that cost.

It is an exact rewrite (float32 throughout; only the order of rounding differs). `export_policy`
checks it against `DiffusionPolicy.sample` before writing it. A network with a memory mask (a
non-delayed layout) is not covered: `supports()` is False and the export keeps the traced graph.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from protocol.spaces import ONNX_INPUTS, ONNX_OUTPUTS
from trainer.policy import DiffusionPolicy
from trainer.scheduler import sampling_timesteps

MS_DOMAIN = "com.microsoft"
LN_EPS = 1e-5  # nn.LayerNorm's default, used by every norm of the network
ATTENTION_KINDS = ("contrib", "matmul")
NORM_KINDS = ("add", "skip")


@dataclass(frozen=True)
class FusionOptions:
    """Which kernels the fused graph uses (all exact; the defaults measured fastest on one core).

    self_attention / cross_attention: "contrib" (com.microsoft `Attention` / `MultiHeadAttention`,
    fastest at batch 1) or "matmul" (batched MatMul + Softmax over (B, H, ·, ·)); norm: "add" (`Add` + `LayerNormalization`)
    or "skip" (`SkipLayerNormalization` + `BiasGelu`).
    """

    self_attention: str = "contrib"
    cross_attention: str = "contrib"
    norm: str = "add"

    def __post_init__(self) -> None:
        for name in ("self_attention", "cross_attention"):
            if getattr(self, name) not in ATTENTION_KINDS:
                raise ValueError(
                    f"`{name}` must be one of {ATTENTION_KINDS}. Got {getattr(self, name)!r}."
                )
        if self.norm not in NORM_KINDS:
            raise ValueError(f"`norm` must be one of {NORM_KINDS}. Got {self.norm!r}.")


def _np(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().float().numpy().copy()


def supports(policy: DiffusionPolicy) -> bool:
    """Whether `build_fused_model` covers this network (all-visible memory: delayed inputs)."""
    return policy.network.memory_mask is None


class _Builder:
    """Accumulates nodes and initializers for one policy; one method per network part."""

    def __init__(self, policy: DiffusionPolicy, options: FusionOptions) -> None:
        self.policy, self.net, self.opt = policy, policy.network, options
        cfg = policy.network.cfg
        self.n, self.d, self.heads = cfg.horizon, cfg.d_model, cfg.n_heads
        self.dh = self.d // self.heads
        self.scale = 1.0 / float(np.sqrt(self.dh))
        self.nodes: list[Any] = []
        self.inits: list[Any] = []
        self._consts: dict[tuple, str] = {}
        self._count = 0

    # --- primitives ---------------------------------------------------------------------
    def const(self, name: str, value: Any) -> str:
        """An initializer; equal contents share one (a layer's weights are built once per step,
        and every step must read the same copy, or S copies would crowd the caches)."""
        from onnx import numpy_helper

        arr = np.asarray(value)
        arr = arr.astype(np.int64) if arr.dtype.kind in "iub" else arr.astype(np.float32)
        key = (arr.dtype.str, arr.shape, hashlib.sha1(arr.tobytes()).hexdigest())
        if key not in self._consts:
            self._consts[key] = f"{name}_{len(self.inits)}"
            self.inits.append(numpy_helper.from_array(arr, self._consts[key]))
        return self._consts[key]

    def op(self, op_type: str, inputs: list[str], n_out: int = 1, domain: str = "", **attrs):
        from onnx import helper

        self._count += 1
        outs = [f"{op_type.lower()}{self._count}_{i}" for i in range(n_out)]
        self.nodes.append(
            helper.make_node(
                op_type, inputs, outs, f"{op_type}{self._count}", domain=domain, **attrs
            )
        )
        return outs[0] if n_out == 1 else outs

    def gemm(self, x: str, w: np.ndarray, b: np.ndarray, name: str) -> str:
        """(M, K) @ w (K, N) + b (N,): one node."""
        return self.op("Gemm", [x, self.const(f"{name}_w", w), self.const(f"{name}_b", b)])

    def linear(self, x: str, layer: torch.nn.Linear, name: str, scale: float = 1.0) -> str:
        return self.gemm(x, _np(layer.weight).T * scale, _np(layer.bias) * scale, name)

    def layer_norm(self, x: str, norm: torch.nn.LayerNorm) -> str:
        g, b = self.const("ln_g", _np(norm.weight)), self.const("ln_b", _np(norm.bias))
        return self.op("LayerNormalization", [x, g, b], axis=-1, epsilon=LN_EPS)

    def residual_norm(self, y, x, bias, norm) -> tuple[str, str]:
        """x + y (+ bias, when y came without it) and LayerNorm of the sum: (normed, sum)."""
        if bias is None:
            s = self.op("Add", [y, x])
            return self.layer_norm(s, norm), s
        g, b = self.const("ln_g", _np(norm.weight)), self.const("ln_b", _np(norm.bias))
        outs = self.op(
            "SkipLayerNormalization",
            [y, x, g, b, self.const("bias", _np(bias))],
            n_out=4,
            domain=MS_DOMAIN,
            epsilon=LN_EPS,
        )
        return outs[0], outs[3]

    def out_proj(self, x: str, layer: torch.nn.Linear, name: str) -> tuple[str, Any]:
        """Output projection; with `SkipLayerNormalization` its bias goes into the norm."""
        if self.opt.norm == "skip":
            return self.op("MatMul", [x, self.const(f"{name}_w", _np(layer.weight).T)]), layer.bias
        return self.linear(x, layer, name), None

    def to_heads(self, x2d: str, parts: int = 1) -> str:
        """(B·n, parts·d) -> (B, parts·H, n, dh)."""
        x = self.op(
            "Reshape", [x2d, self.const("shape", [-1, self.n, parts * self.heads, self.dh])]
        )
        return self.op("Transpose", [x], perm=[0, 2, 1, 3])

    def from_heads(self, x: str) -> str:
        """(B, H, n, dh) -> (B·n, d)."""
        x = self.op("Transpose", [x], perm=[0, 2, 1, 3])
        return self.op("Reshape", [x, self.const("shape", [-1, self.d])])

    def attend(self, q: str, k: str, v: str, mask: str | None) -> str:
        """softmax(q k^T [+ mask]) v over (B, H, ·, dh); the scale is already in q."""
        s = self.op("FusedMatMul", [q, k], domain=MS_DOMAIN, transB=1)
        if mask is not None:
            s = self.op("Add", [s, mask])
        return self.op("MatMul", [self.op("Softmax", [s], axis=-1), v])

    def to_3d(self, x2d: str) -> str:
        return self.op("Reshape", [x2d, self.const("shape", [-1, self.n, self.d])])

    # --- network parts ------------------------------------------------------------------
    def memory(self) -> str:
        """Normalized I/O and goal tokens through their encoders + position embeddings (B, 2h, d)."""
        net, norm = self.net, self.policy.normalizer
        h = net.cfg.history
        pos = _np(net.cond_pos_emb)[0]  # (1+2h, d)
        io = self.op("Concat", ["state_history", "action_history"], axis=2)  # (B, h, ds+da), raw
        io_scale = np.concatenate([_np(norm.state.scale), _np(norm.action.scale)])
        io_offset = np.concatenate([_np(norm.state.offset), _np(norm.action.offset)])
        goal = (_np(norm.goal.scale), _np(norm.goal.offset))
        tokens = []
        for x, enc, (sc, off), p, name in (
            (io, net.io_encoder, (io_scale, io_offset), pos[1 : 1 + h], "io"),
            ("goal_history", net.goal_encoder, goal, pos[1 + h :], "goal"),
        ):
            first, second = enc[0], enc[2]
            w = _np(first.weight)  # (d, d_in); x_n = x * scale + offset folded in
            y = self.op("MatMul", [x, self.const(f"{name}_w0", (w * sc[None, :]).T)])
            y = self.op("Add", [y, self.const(f"{name}_b0", _np(first.bias) + w @ off)])
            y = self.op("Mul", [y, self.op("Tanh", [self.op("Softplus", [y])])])  # Mish
            y = self.op("MatMul", [y, self.const(f"{name}_w1", _np(second.weight).T)])
            tokens.append(self.op("Add", [y, self.const(f"{name}_b1", _np(second.bias) + p)]))
        return self.op("Concat", tokens, axis=1)

    def time_kv(self, timesteps: list[int]) -> np.ndarray:
        """(S, L, 2, H, 1, dh): each step's timestep-token K and V for every layer."""
        out = []
        with torch.no_grad():
            for t in timesteps:
                tok = self.net.time_token(torch.full((1,), t, dtype=torch.long))  # (1, 1, d)
                kv = [torch.stack(layer.cross_attn.project_kv(tok)) for layer in self.net.layers]
                out.append(torch.stack(kv)[:, :, 0])  # (L, 2, H, 1, dh)
        return _np(torch.stack(out))

    def memory_kv(self, memory: str, time_kv: np.ndarray, batch: str) -> list[list[tuple]]:
        """[step][layer] -> (k_t, v_t, K_c, V_c): the step's timestep-token key/value and the
        layer's memory key/value (B, H, 2h, dh), projected once per call by one MatMul.

        For `contrib` cross-attention k_t, v_t are (B, 1, d) (one Expand + one Split for all
        steps; `MultiHeadAttention` appends them to K_c, V_c as its `past_key`/`past_value`);
        for `matmul` they are constants (1, H, 1, dh) broadcast over the batch.
        """
        steps, n_layers, _, heads, _, dh = time_kv.shape
        layers = self.net.layers
        w = np.concatenate([_np(la.cross_attn.kv_proj.weight).T for la in layers], axis=1)
        b = np.concatenate([_np(la.cross_attn.kv_proj.bias) for la in layers])
        kv = self.op("MatMul", [memory, self.const("mem_kv_w", w)])
        kv = self.op("Add", [kv, self.const("mem_kv_b", b)])  # (B, 2h, L·2·d)
        mem = 2 * self.net.cfg.history
        kv = self.op("Reshape", [kv, self.const("shape", [-1, mem, n_layers * 2 * heads, dh])])
        kv = self.op("Transpose", [kv], perm=[0, 2, 1, 3])  # (B, L·2·H, 2h, dh)
        cond = self.op("Split", [kv], n_out=n_layers * 2, axis=1)  # (B, H, 2h, dh) each
        if self.opt.cross_attention == "contrib":
            flat = time_kv[:, :, :, :, 0, :].reshape(1, steps * n_layers * 2, heads * dh)
            count = self.const("d", [steps * n_layers * 2, heads * dh])
            shape = self.op("Concat", [batch, count], axis=0)
            tok = self.op("Expand", [self.const("time_kv", flat), shape])  # (B, S·L·2, d)
            parts = self.op("Split", [tok], n_out=steps * n_layers * 2, axis=1)  # (B, 1, d)
            time_parts = [parts[i] for i in range(steps * n_layers * 2)]
        else:
            time_parts = [
                self.const("time_kv", time_kv[j, i, kv_][None])  # (1, H, 1, dh)
                for j in range(steps)
                for i in range(n_layers)
                for kv_ in range(2)
            ]
        return [
            [
                (
                    *time_parts[(j * n_layers + i) * 2 : (j * n_layers + i) * 2 + 2],
                    cond[2 * i],
                    cond[2 * i + 1],
                )
                for i in range(n_layers)
            ]
            for j in range(steps)
        ]

    def self_attention(self, ln: str, layer) -> str:
        sa = layer.self_attn
        w = np.concatenate([_np(sa.q_proj.weight).T, _np(sa.kv_proj.weight).T], axis=1)  # (d, 3d)
        b = np.concatenate([_np(sa.q_proj.bias), _np(sa.kv_proj.bias)])
        if self.opt.self_attention == "contrib":
            att = self.op(
                "Attention",
                [self.to_3d(ln), self.const("qkv_w", w), self.const("qkv_b", b)],
                domain=MS_DOMAIN,
                num_heads=self.heads,
                unidirectional=1,
            )
            return self.op("Reshape", [att, self.const("shape", [-1, self.d])])
        w[:, : self.d] *= self.scale
        b[: self.d] *= self.scale
        mask = self.const("causal", _np(self.net.self_mask))  # (n, n) additive
        qkv = self.to_heads(self.gemm(ln, w, b, "qkv"), parts=3)  # (B, 3H, n, dh)
        q, k, v = self.op("Split", [qkv], n_out=3, axis=1)
        return self.from_heads(self.attend(q, k, v, mask))

    def cross_attention(self, ln: str, layer, k_t: str, v_t: str, k_c: str, v_c: str) -> str:
        """Attention over [timestep token, memory] (no mask, so the key order is free)."""
        ca = layer.cross_attn
        if self.opt.cross_attention == "contrib":
            q = self.to_3d(self.linear(ln, ca.q_proj, "ca_q"))
            att = self.op(
                "MultiHeadAttention",
                [q, k_t, v_t, "", "", "", k_c, v_c],
                n_out=3,
                domain=MS_DOMAIN,
                num_heads=self.heads,
            )[0]
            return self.op("Reshape", [att, self.const("shape", [-1, self.d])])
        q = self.to_heads(self.linear(ln, ca.q_proj, "ca_q", scale=self.scale))  # (B, H, n, dh)
        s_t = self.op("FusedMatMul", [q, k_t], domain=MS_DOMAIN, transB=1)  # (B, H, n, 1)
        s_c = self.op("FusedMatMul", [q, k_c], domain=MS_DOMAIN, transB=1)  # (B, H, n, 2h)
        p = self.op("Softmax", [self.op("Concat", [s_t, s_c], axis=-1)], axis=-1)
        mem = 2 * self.net.cfg.history
        p_t, p_c = self.op("Split", [p, self.const("split", [1, mem])], n_out=2, axis=-1)
        out = self.op("Add", [self.op("MatMul", [p_t, v_t]), self.op("MatMul", [p_c, v_c])])
        return self.from_heads(out)

    def ffn(self, ln: str, layer) -> tuple[str, Any]:
        fc1, fc2 = layer.ffn[0], layer.ffn[3]
        if self.opt.norm == "skip":
            f = self.op("MatMul", [ln, self.const("fc1_w", _np(fc1.weight).T)])
            f = self.op("BiasGelu", [f, self.const("fc1_b", _np(fc1.bias))], domain=MS_DOMAIN)
        else:
            f = self.op("Gelu", [self.linear(ln, fc1, "fc1")], domain=MS_DOMAIN)  # exact (erf)
        return self.out_proj(f, fc2, "fc2")

    def denoise(self, x_emb: str, kv_step: list[tuple]) -> str:
        """Decoder stack + output norm for one step: tokens (B·n, d) -> norm_out(x) (B·n, d)."""
        layers = self.net.layers
        x, ln = x_emb, self.layer_norm(x_emb, layers[0].norm1)
        for i, layer in enumerate(layers):
            y, bias = self.out_proj(
                self.self_attention(ln, layer), layer.self_attn.out_proj, "sa_o"
            )
            ln, x = self.residual_norm(y, x, bias, layer.norm2)
            att = self.cross_attention(ln, layer, *kv_step[i])
            y, bias = self.out_proj(att, layer.cross_attn.out_proj, "ca_o")
            ln, x = self.residual_norm(y, x, bias, layer.norm3)
            y, bias = self.ffn(ln, layer)
            nxt = layers[i + 1].norm1 if i + 1 < len(layers) else self.net.norm_out
            ln, x = self.residual_norm(y, x, bias, nxt)
        return ln


def _coefficients(policy: DiffusionPolicy, sampler: str, timesteps: list[int], steps: int):
    """Per step (x0_eps, x0_scale, x0_coef, x_coef, eps_coef) and the (S,) noise scales.

    x0 = clip((x - x0_eps·eps)·x0_scale); x' = x0_coef·x0 + x_coef·x + eps_coef·eps + σ_j·z_j,
    exactly `scheduler.ddpm_step` / `ddim_step`; σ_0 = 1 scales the initial sample noise[:, 0].
    """
    ac = policy.schedule.alphas_cumprod
    ratio = policy.schedule.num_train_timesteps // steps

    def ab(t: int) -> float:
        return float(ac[t]) if t >= 0 else 1.0

    coefs, sigma = [], [1.0]
    for t in timesteps:
        a_t = ab(t)
        if sampler == "ddpm":
            a_prev = ab(t - 1)
            beta_t = 1.0 - a_t / a_prev
            coefs.append(
                (
                    (1 - a_t) ** 0.5,
                    1 / a_t**0.5,
                    a_prev**0.5 * beta_t / (1 - a_t),
                    (a_t / a_prev) ** 0.5 * (1 - a_prev) / (1 - a_t),
                    0.0,
                )
            )
            sigma.append(max((1 - a_prev) / (1 - a_t) * beta_t, 1e-20) ** 0.5)
        else:
            a_prev = ab(t - ratio)
            coefs.append(((1 - a_t) ** 0.5, 1 / a_t**0.5, a_prev**0.5, 0.0, (1 - a_prev) ** 0.5))
    return coefs, np.asarray(sigma[:steps], np.float32)


def build_fused_model(
    policy: DiffusionPolicy,
    sampler: str,
    steps: int,
    options: FusionOptions | None = None,
    opset: int = 17,
):
    """The fused ONNX model (no metadata) of `policy.sample(..., sampler=sampler, steps=steps)`.

    I/O as the traced export: `protocol.spaces.ONNX_INPUTS` -> `ONNX_OUTPUTS`, dynamic batch.
    """
    from onnx import TensorProto, helper

    if not supports(policy):
        raise ValueError("the fused graph needs an all-visible memory (delayed inputs)")
    policy = policy.cpu().eval()
    g = _Builder(policy, options or FusionOptions())
    net, cfg = policy.network, policy.config
    n, da, d = cfg.horizon, cfg.action_dim, cfg.d_model
    diffusion = policy.is_diffusion and sampler != "none"
    timesteps = sampling_timesteps(policy.schedule, sampler, steps) if diffusion else [0]
    batch = g.op("Slice", [g.op("Shape", ["state_history"]), g.const("i", [0]), g.const("i", [1])])
    kv = g.memory_kv(g.memory(), g.time_kv(timesteps), batch)
    emb_b = _np(net.action_emb.bias) + _np(net.action_pos_emb)[0]  # (n, d)
    head = (_np(net.head.weight).T, _np(net.head.bias))
    shape_2d, shape_3d = g.const("shape", [-1, d]), g.const("shape", [-1, n, da])

    def eps_of(tokens: str) -> str:  # (B·n, d) -> (B, n, da)
        return g.op("Reshape", [g.gemm(tokens, *head, "head"), shape_3d])

    if diffusion:
        noise = g.op("Reshape", ["noise", g.const("shape", [0, steps * n, da])])
        coefs, sigma = _coefficients(policy, sampler, timesteps, steps)
        sample_prediction = cfg.prediction == "sample"
        clip = float(cfg.clip_sample)
        if sampler == "ddpm":
            noise = g.op("Mul", [noise, g.const("sigma", np.repeat(sigma, n)[None, :, None])])
        noises = g.op("Split", [noise], n_out=steps, axis=1) if steps > 1 else [noise]
        x = noises[0]  # x_K (B, n, da)
        emb_w, emb_b_c = g.const("emb_w", _np(net.action_emb.weight).T), g.const("emb_b", emb_b)
        for j, (x0_eps, x0_scale, x0_coef, x_coef, eps_coef) in enumerate(coefs):
            x_emb = g.op("Reshape", [g.op("Add", [g.op("MatMul", [x, emb_w]), emb_b_c]), shape_2d])
            out = eps_of(g.denoise(x_emb, kv[j]))
            if sample_prediction:  # the network gives x0; DDIM also needs its implied noise
                x0 = out
                a_t = float(policy.schedule.alphas_cumprod[timesteps[j]])
                eps = g.op(
                    "Mul",
                    [
                        g.op("Sub", [x, g.op("Mul", [out, g.const("c", a_t**0.5)])]),
                        g.const("c", 1.0 / (1.0 - a_t) ** 0.5),
                    ],
                )
            else:
                eps = out
                x0 = g.op("Sub", [x, g.op("Mul", [eps, g.const("c", x0_eps)])])
                x0 = g.op("Mul", [x0, g.const("c", x0_scale)])
            x0 = g.op("Clip", [x0, g.const("lo", -clip), g.const("hi", clip)])
            prev = g.op("Mul", [x0, g.const("c", x0_coef)])
            other, coef = (x, x_coef) if sampler == "ddpm" else (eps, eps_coef)
            x = g.op("Add", [prev, g.op("Mul", [other, g.const("c", coef)])])
            if sampler == "ddpm" and timesteps[j] > 0:
                x = g.op("Add", [x, noises[j + 1]])  # pre-scaled by σ
    else:  # regression (TF-RHC): one pass from zero actions at t = 0
        rep = g.op("Concat", [batch, g.const("d", [n, d])], axis=0)
        x_emb = g.op("Reshape", [g.op("Expand", [g.const("emb_b", emb_b[None]), rep]), shape_2d])
        x = eps_of(g.denoise(x_emb, kv[0]))
    a = policy.normalizer.action
    inv = 1.0 / _np(a.scale)
    out = g.op("Mul", [x, g.const("unnorm_s", inv)])
    g.nodes.append(
        helper.make_node("Add", [out, g.const("unnorm_o", -_np(a.offset) * inv)], [ONNX_OUTPUTS[0]])
    )
    dims = {
        "state_history": [cfg.history, cfg.state_dim],
        "action_history": [cfg.history, cfg.action_dim],
        "goal_history": [cfg.history, cfg.goal_dim],
        "noise": [steps, n, da],
    }
    f32 = TensorProto.FLOAT
    inputs = [helper.make_tensor_value_info(k, f32, ["batch", *dims[k]]) for k in ONNX_INPUTS]
    outputs = [helper.make_tensor_value_info(ONNX_OUTPUTS[0], f32, ["batch", n, da])]
    graph = helper.make_graph(g.nodes, "diffuseloco_fused", inputs, outputs, g.inits)
    return helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", opset), helper.make_opsetid(MS_DOMAIN, 1)],
        producer_name="diffuseloco.trainer",
    )
