"""Export a policy to one self-contained ONNX checkpoint (docs/architecture.md §6).

Run:
    diffuseloco export runs/NAME --out checkpoints/NAME.onnx [--sampler ddpm|ddim --steps S]

The graph computes `DiffusionPolicy.sample`: input normalization, the I/O and goal encoders and
the memory-side cross-attention K/V once per call, all S denoising steps unrolled, un-normalization
of the output. Inputs/outputs follow `protocol.spaces.ONNX_INPUTS/ONNX_OUTPUTS` with a dynamic batch
axis; metadata is JSON under `metadata_props[ONNX_METADATA_KEY]` (its `inference_graph` says which
form was written).

Two forms (`graph=`): "fused" (the default, `trainer.onnx_optimize`: the same function written
with few, fused ONNX Runtime nodes per step and every input-independent term precomputed; checked
against `policy.sample` before it is written) and "traced" (`torch.onnx.export` of the loop with
the legacy TorchScript exporter, `dynamo=False`: the dynamo exporter is slow on unrolled graphs and
writes external weights, FACTS.md). Networks the fused builder does not cover export traced.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import io
import json
import logging
import warnings
from pathlib import Path
from typing import Any

import torch
from torch import nn

from protocol import go1
from protocol.checkpoint_metadata import (
    FORMAT_VERSION,
    INFERENCE_GRAPHS,
    WEIGHT_FORMS,
    CheckpointMetadata,
)
from protocol.spaces import ACTION_MODE, GOAL_FIELDS, ONNX_INPUTS, ONNX_METADATA_KEY, ONNX_OUTPUTS
from protocol.version import PROTOCOL_VERSION
from trainer.config import ExperimentConfig, get_config
from trainer.policy import DiffusionPolicy
from trainer.rundir import atomic_write_bytes, load_run

logger = logging.getLogger(__name__)

OPSET = 17
FUSED_PARITY_ATOL = 1e-4  # the fused graph must match `policy.sample` this closely (raw units)
# 8-bit weights change the actions (the closed-loop suite decides whether that is acceptable);
# beyond this the quantization itself is broken (rad, raw units).
INT8_PARITY_ATOL = 0.25


class ExportGraph(nn.Module):
    """`DiffusionPolicy.sample` with the sampler fixed, in the checkpoint's I/O order."""

    def __init__(self, policy: DiffusionPolicy, sampler: str, steps: int) -> None:
        super().__init__()
        self.policy, self.sampler, self.steps = policy, sampler, steps

    def forward(
        self,
        state_history: torch.Tensor,
        action_history: torch.Tensor,
        goal_history: torch.Tensor,
        noise: torch.Tensor,
    ) -> torch.Tensor:
        actions = self.policy.sample(
            state_history,
            action_history,
            goal_history,
            noise,
            sampler=self.sampler,
            steps=self.steps,
        )
        if self.sampler == "none":
            # Keep `noise` a live graph input (the signature is fixed); adds exactly zero.
            actions = actions + 0.0 * noise[:, :1, :, :].sum(dim=(1, 2), keepdim=True)[:, 0]
        return actions


def resolve_sampler(
    policy: DiffusionPolicy, sampler: str | None, steps: int | None
) -> tuple[str, int]:
    if not policy.is_diffusion:
        if sampler not in (None, "none"):
            raise ValueError(f"`sampler` must be 'none' for a regression policy. Got {sampler!r}.")
        return "none", 1
    sampler = sampler or policy.config.sampler
    if sampler not in ("ddpm", "ddim"):
        raise ValueError(f"`sampler` must be 'ddpm' or 'ddim'. Got {sampler!r}.")
    k = policy.schedule.num_train_timesteps
    if sampler == "ddpm":
        if steps not in (None, k):
            raise ValueError(f"`steps` must be {k} (= training steps) for DDPM. Got {steps}.")
        return sampler, k
    steps = policy.sampling_steps(sampler, steps)
    if not 0 < steps <= k:
        raise ValueError(f"`steps` must lie in [1, {k}] for DDIM. Got {steps}.")
    return sampler, steps


def build_metadata(
    policy: DiffusionPolicy,
    config: ExperimentConfig,
    dataset_info: dict[str, Any],
    sampler: str,
    steps: int,
    name: str,
) -> CheckpointMetadata:
    """The checkpoint's metadata; raises CheckpointMetadataError for one the server would refuse."""
    mc = policy.config
    return CheckpointMetadata(
        format_version=FORMAT_VERSION,
        protocol_version=PROTOCOL_VERSION,
        state_dim=mc.state_dim,
        action_dim=mc.action_dim,
        goal_dim=mc.goal_dim,
        history=mc.history,
        horizon=mc.horizon,
        sampler=sampler,
        sampling_steps=steps,
        train_steps=mc.train_steps,
        # the go1 defaults stand in where a run's dataset carried no such attribute (random checkpoints)
        goal_ranges=dataset_info.get("goal_ranges") or go1.FALLBACK_GOAL_RANGES,
        action_mode=ACTION_MODE,
        pd_gains=dataset_info.get("pd_gains") or go1.NOMINAL_PD_GAINS,
        default_goal=dataset_info.get("default_goal") or go1.DEFAULT_GOAL,
        train_config=config.to_dict(),
        dataset_fingerprint=dataset_info.get("fingerprint") or "none",
        # the experts whose gaits the model saw (the control page lists them)
        trained_gaits=tuple(config.train.experts or dataset_info.get("expert_names") or ()),
        stand_action=tuple(dataset_info.get("stand_action") or go1.HOME_POSE),
        name=name,
        created=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        goal_fields=GOAL_FIELDS,
    )


def _parity_feeds(policy: DiffusionPolicy, steps: int, batch: int, seed: int) -> dict:
    """Raw inputs spread over the normalizers' ranges (plus a margin) for the parity check."""
    gen = torch.Generator().manual_seed(seed)
    mc, n = policy.config, policy.normalizer

    def raw(norm, *shape: int) -> torch.Tensor:  # uniform on [-1.2, 1.2] in normalized units
        u = torch.rand(*shape, generator=gen) * 2.4 - 1.2
        return (u - norm.offset) / norm.scale

    return {
        "state_history": raw(n.state, batch, mc.history, mc.state_dim),
        "action_history": raw(n.action, batch, mc.history, mc.action_dim),
        "goal_history": raw(n.goal, batch, mc.history, mc.goal_dim),
        "noise": torch.randn(batch, steps, mc.horizon, mc.action_dim, generator=gen),
    }


def _cpu_session(model_bytes: bytes):
    """One-thread CPU ONNX Runtime session for the parity checks."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    return ort.InferenceSession(model_bytes, opts, providers=["CPUExecutionProvider"])


def _quantized(model: Any, weights: str) -> Any:
    """The fused fp32 `model` in the 8-bit form `weights` names ("int8" or "int8dyn")."""
    from trainer.onnx_quantize import quantize_dynamic_int8, quantize_weights

    if weights == "int8":
        return quantize_weights(model, bits=8)
    return quantize_dynamic_int8(model, per_channel=True)


def _write_checkpoint(model: Any, meta: CheckpointMetadata, out_path: Path) -> None:
    """`model` with `meta` under ONNX_METADATA_KEY, checked, written atomically to `out_path`."""
    import onnx

    entry = model.metadata_props.add()
    entry.key, entry.value = ONNX_METADATA_KEY, meta.to_json()
    model.producer_name = "diffuseloco.trainer"
    onnx.checker.check_model(model)
    atomic_write_bytes(out_path, model.SerializeToString())


def check_parity(model_bytes: bytes, policy: DiffusionPolicy, sampler: str, steps: int) -> float:
    """Max |ONNX - policy.sample| over a few random batches (sizes 1 and 3), in raw units."""
    sess = _cpu_session(model_bytes)
    worst = 0.0
    for seed, batch in enumerate((1, 3, 1)):
        feed = _parity_feeds(policy, steps, batch, seed)
        with torch.no_grad():
            ref = policy.sample(*(feed[k] for k in ONNX_INPUTS), sampler=sampler, steps=steps)
        (out,) = sess.run(None, {k: v.numpy() for k, v in feed.items()})
        worst = max(worst, float((torch.from_numpy(out) - ref).abs().max()))
    return worst


def _traced_model(policy: DiffusionPolicy, sampler: str, steps: int):
    import onnx

    graph = ExportGraph(policy, sampler, steps).eval()
    mc = policy.config
    b = 2  # any batch; the axis is dynamic
    example = (
        torch.zeros(b, mc.history, mc.state_dim),
        torch.zeros(b, mc.history, mc.action_dim),
        torch.zeros(b, mc.history, mc.goal_dim),
        torch.zeros(b, steps, mc.horizon, mc.action_dim),
    )
    dynamic = {k: {0: "batch"} for k in (*ONNX_INPUTS, *ONNX_OUTPUTS)}
    buf = io.BytesIO()
    fastpath = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)
    try:
        with torch.no_grad(), warnings.catch_warnings():
            # Shapes, steps and schedule constants are fixed at export time on purpose.
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.simplefilter("ignore", DeprecationWarning)  # the legacy exporter, chosen
            torch.onnx.export(
                graph,
                example,
                buf,
                input_names=list(ONNX_INPUTS),
                output_names=list(ONNX_OUTPUTS),
                dynamic_axes=dynamic,
                opset_version=OPSET,
                do_constant_folding=True,
                dynamo=False,
            )
    finally:
        torch.backends.mha.set_fastpath_enabled(fastpath)
    return onnx.load_from_string(buf.getvalue())


def export_policy(
    policy: DiffusionPolicy,
    out_path: str | Path,
    *,
    config: ExperimentConfig,
    dataset_info: dict[str, Any] | None = None,
    sampler: str | None = None,
    steps: int | None = None,
    name: str | None = None,
    graph: str = "fused",
    weights: str = "fp32",
) -> Path:
    """Write `policy.sample` to `out_path` (single file, opset 17) with its metadata.

    `graph`: "fused" (default; falls back to "traced" for a network it does not cover) or
    "traced". A fused graph that differs from `policy.sample` by more than FUSED_PARITY_ATOL
    raises RuntimeError (nothing is written). `weights`: "fp32" (default), "int8" (fused graph
    only: the per-step matrices as 8-bit `MatMulNBits`, see `trainer.onnx_quantize`) or
    "int8dyn" (the same matrices dynamically quantized, 8-bit activations and per-channel
    weights: `quantize_dynamic_int8`); both lossy, so their parity is recorded, and only a
    quantization off by more than INT8_PARITY_ATOL raises.
    """

    from trainer import onnx_optimize

    if graph not in INFERENCE_GRAPHS:
        raise ValueError(f"`graph` must be one of {INFERENCE_GRAPHS}. Got {graph!r}.")
    if weights not in WEIGHT_FORMS:
        raise ValueError(f"`weights` must be one of {WEIGHT_FORMS}. Got {weights!r}.")
    out_path = Path(out_path)
    sampler, steps = resolve_sampler(policy, sampler, steps)
    policy = policy.cpu().eval()
    if graph == "fused" and not onnx_optimize.supports(policy):
        logger.warning("the fused graph does not cover this network; exporting the traced graph")
        graph = "traced"
    if weights != "fp32" and graph != "fused":
        raise ValueError(f"{weights} weights need the fused graph; this export is {graph!r}")
    # Built (and validated) before the graph, so metadata the server would refuse fails fast.
    meta = build_metadata(policy, config, dataset_info or {}, sampler, steps, name or out_path.stem)
    graph_facts: dict[str, Any] = {"inference_graph": graph, "weights": weights}
    if graph == "fused":
        model = onnx_optimize.build_fused_model(policy, sampler, steps, opset=OPSET)
        diff = check_parity(model.SerializeToString(), policy, sampler, steps)
        if not diff <= FUSED_PARITY_ATOL:
            raise RuntimeError(
                f"fused graph differs from policy.sample by {diff:.2e} > {FUSED_PARITY_ATOL}"
            )
        graph_facts["fused_parity_max_abs"] = diff
        if weights in ("int8", "int8dyn"):
            model = _quantized(model, weights)
            diff = check_parity(model.SerializeToString(), policy, sampler, steps)
            if not diff <= INT8_PARITY_ATOL:
                raise RuntimeError(
                    f"{weights} graph differs from policy.sample by {diff:.3f} > {INT8_PARITY_ATOL}"
                )
            graph_facts["weights_parity_max_abs"] = diff
    else:
        model = _traced_model(policy, sampler, steps)
    meta = dataclasses.replace(meta, **graph_facts)  # validated again
    _write_checkpoint(model, meta, out_path)
    logger.info(
        "exported %s (%s, %d steps, %s graph, %s weights) to %s",
        config.name,
        sampler,
        steps,
        graph,
        weights,
        out_path,
    )
    return out_path


def export_run(
    run_dir: str | Path,
    out_path: str | Path,
    sampler: str | None = None,
    steps: int | None = None,
    graph: str = "fused",
    weights: str = "fp32",
) -> Path:
    """Export the EMA weights of a training run."""
    run = load_run(run_dir)
    return export_policy(
        run.policy,
        out_path,
        config=run.config,
        dataset_info=run.dataset_info,
        sampler=sampler,
        steps=steps,
        name=Path(out_path).stem,
        graph=graph,
        weights=weights,
    )


def random_policy(config: str | ExperimentConfig = "tiny", seed: int = 0) -> DiffusionPolicy:
    """An untrained policy with plausible Go1 normalizer ranges (tests and benchmarks)."""
    cfg = get_config(config) if isinstance(config, str) else config
    torch.manual_seed(seed)
    policy = DiffusionPolicy(cfg.model).eval()
    n = policy.normalizer
    home = torch.tensor(go1.HOME_POSE)
    n.action.set_range(home - 0.6, home + 0.6)
    spread = torch.cat(
        [torch.full((12,), 0.6), torch.full((12,), 10.0), torch.ones(3), torch.full((3,), 3.0)]
    )
    center = torch.cat([home, torch.zeros(18)])  # joint pos, joint vel, gravity, angular vel
    n.state.set_range(center - spread, center + spread)
    n.goal.set_range(
        [go1.FALLBACK_GOAL_RANGES[f][0] for f in GOAL_FIELDS],
        [go1.FALLBACK_GOAL_RANGES[f][1] for f in GOAL_FIELDS],
    )
    return policy


def export_random_checkpoint(
    path: str | Path,
    config: str = "tiny",
    *,
    sampler: str | None = None,
    steps: int | None = None,
    seed: int = 0,
    graph: str = "fused",
    weights: str = "fp32",
) -> Path:
    """Write a valid, untrained .onnx checkpoint (for server/robot tests; ~1 s for `tiny`)."""
    cfg = get_config(config)
    policy = random_policy(cfg, seed)
    info = {"fingerprint": f"random:{config}:{seed}", "stand_action": list(go1.HOME_POSE)}
    return export_policy(
        policy,
        path,
        config=cfg,
        dataset_info=info,
        sampler=sampler,
        steps=steps,
        name=Path(path).stem,
        graph=graph,
        weights=weights,
    )


# Around the stand, as a walking robot's inputs are: the spread of each state field (raw units).
_STAND_SPREAD = {"joint_pos": 0.4, "joint_vel": 4.0, "projected_gravity": 0.2, "base_ang_vel": 1.0}


def _checkpoint_feeds(meta: CheckpointMetadata, batch: int, seed: int) -> dict:
    """Raw inputs for comparing two forms of one checkpoint without its run (which holds the
    normalizer ranges `_parity_feeds` spreads over): states and actions around the stand, goals
    over the checkpoint's goal ranges."""
    import numpy as np

    from protocol.spaces import state_slice

    rng = np.random.default_rng(seed)
    h = meta.history
    stand = np.asarray(meta.stand_action, np.float32)
    states = np.zeros((batch, h, meta.state_dim), np.float32)
    for name, spread in _STAND_SPREAD.items():
        cols = state_slice(name)
        states[..., cols] = rng.uniform(-spread, spread, states[..., cols].shape)
    states[..., state_slice("joint_pos")] += stand
    states[..., state_slice("projected_gravity").stop - 1] -= 1.0  # a roughly level base
    actions = stand + rng.uniform(-0.4, 0.4, (batch, h, meta.action_dim))
    low, high = (np.array([meta.goal_ranges[f][i] for f in meta.goal_fields]) for i in (0, 1))
    goals = rng.uniform(low, high, (batch, h, meta.goal_dim))
    noise = rng.standard_normal((batch, meta.sampling_steps, meta.horizon, meta.action_dim))
    feeds = (states, actions, goals, noise)
    return {k: v.astype(np.float32) for k, v in zip(ONNX_INPUTS, feeds, strict=True)}


def quantize_checkpoint(src: str | Path, out_path: str | Path, weights: str = "int8") -> Path:
    """The 8-bit form (`weights`: "int8" or "int8dyn", as `export_policy` writes them) of an
    exported fp32 fused checkpoint, without its training run: the same weights, sampler and
    metadata. Its parity is measured against the fp32 file (`_checkpoint_feeds`) and recorded; a
    quantization off by more than INT8_PARITY_ATOL raises, and nothing is written."""
    import onnx

    if weights not in ("int8", "int8dyn"):
        raise ValueError(f"`weights` must be 'int8' or 'int8dyn'. Got {weights!r}.")
    src, out_path = Path(src), Path(out_path)
    meta = CheckpointMetadata.from_dict(read_metadata(src))
    if meta.inference_graph != "fused" or meta.weights != "fp32":
        raise ValueError(
            f"{src} is a {meta.inference_graph} graph with {meta.weights} weights; "
            "only an fp32 fused checkpoint can be quantized"
        )
    model = onnx.load(str(src))
    del model.metadata_props[:]
    quant = _quantized(model, weights)
    reference = _cpu_session(model.SerializeToString())
    quantized = _cpu_session(quant.SerializeToString())
    diff = 0.0
    for seed, batch in enumerate((1, 3, 1)):
        feed = _checkpoint_feeds(meta, batch, seed)
        (a,), (b,) = reference.run(None, feed), quantized.run(None, feed)
        diff = max(diff, float(abs(a - b).max()))
    if not diff <= INT8_PARITY_ATOL:
        raise RuntimeError(f"{weights} graph differs from {src} by {diff:.3f} > {INT8_PARITY_ATOL}")
    meta = dataclasses.replace(
        meta,
        weights=weights,
        weights_parity_max_abs=diff,
        name=out_path.stem,
        created=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    )
    _write_checkpoint(quant, meta, out_path)
    logger.info("quantized %s (%s weights, parity %.3g) to %s", src, weights, diff, out_path)
    return out_path


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The JSON metadata of an exported checkpoint."""
    import onnx

    model = onnx.load(str(path), load_external_data=False)
    for prop in model.metadata_props:
        if prop.key == ONNX_METADATA_KEY:
            return json.loads(prop.value)
    raise KeyError(f"{path} has no `{ONNX_METADATA_KEY}` metadata")
