"""Per-control-step inference latency on ONE thread: PyTorch eager vs every ONNX form, by batch.

    .venv/bin/python bench/inference.py --json bench/results/inference.json
    .venv/bin/python bench/inference.py --models tiny --calls 20 --rounds 1   # smoke
    .venv/bin/python bench/inference.py --models shipped --variants product --batches 1,32  # batching

One control step = one call of the policy: the condition encoders and all S denoising steps.
Models: `walk` and `five-skill` (untrained, `trainer.export.random_policy`, seed 0), `shipped`
(runs/go1_walk, the DDPM run behind checkpoints/go1_walk.onnx; `--shipped-run` overrides) and
`shipped-tf-rhc` (runs/go1_walk_tf_rhc behind checkpoints/go1_walk_tf_rhc.onnx); any config name (e.g.
`tiny`) or `run:DIR` works too. Without the training run (a fresh clone), `shipped*` time the
shipped file as it is (`checkpoint-file`) and every other variant on its architecture (the
`train_config` in its metadata) with random weights. Variants:

- pytorch-eager (the baseline): `DiffusionPolicy.sample` in eval mode under `inference_mode`,
  torch.set_num_threads(1) — the plain sampling loop (it computes the memory K/V once per call);
- pytorch-eager-naive: the loop as the paper's code runs it, the full network (encoders, timestep
  MLP, memory K/V) recomputed at every denoising step (labelled, not the baseline);
- onnx-traced: the legacy `torch.onnx.export` graph (the previous product); onnx-traced+ortopt:
  the same through `onnxruntime.transformers.optimizer` (SkipLayerNorm/BiasGelu fusions);
- fused[self/cross/norm]: `trainer.onnx_optimize` graphs, one per kernel choice
  (`FusionOptions`: self- and cross-attention kernels, residual-norm form);
- product: exactly what the server runs — `diffuseloco export`'s default output loaded by
  `server.engine.InferenceEngine` (ORT CPU, intra/inter-op 1) and called through `.infer`;
- product-iree: the same file through the same engine with `EngineConfig(backend="iree")` (the
  graph compiled by IREE for this CPU, `server.iree_backend`; each batch size of the run
  compiled), only where the `iree` extra is importable;
- product-int8w (lossy): `diffuseloco export --weights int8` (the per-step matrices as 8-bit
  MatMulNBits, `trainer.onnx_quantize`) through the same engine, a form the server also serves;
- product-int8dyn (lossy): the product file with its per-step MatMuls dynamically quantized
  (8-bit activations *and* weights: `DynamicQuantizeMatMul`, MLAS QGEMM, AMX where present;
  `trainer.onnx_quantize.quantize_dynamic_int8`) through the same engine, per-tensor s8 weights
  (`export --weights int8dyn` writes the `[per-channel]` form);
  `product-int8dyn[per-channel]`, `[reduce-range]`, `[u8-weights]`, `[qattention]` (self-attention
  as `QAttention` too) change one setting each; `--variants product-int8dyn` runs all five;
- other lossy variants (flagged): the product graph in fp16 and with 4-bit per-step weights, and
  OpenVINO f32/bf16 on the traced graph when `openvino` is importable.

Each variant is timed in blocks (`--rounds` blocks of calls/rounds calls, each after a warm-up,
variants in turn) so that no variant evicts another's weights between calls. max_abs_diff is
against pytorch-eager on the same inputs and noise (raw joint targets, rad).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from bench._common import (
    finish_machine_info,
    machine_info,
    markdown_table,
    single_thread_env,
    summarize_ms,
    write_json,
)

single_thread_env()

import numpy as np  # noqa: E402

logger = logging.getLogger("bench.inference")
DEFAULT_MODELS = ("walk", "five-skill", "shipped", "shipped-tf-rhc")
SHIPPED = {  # model name -> (training run, the checkpoint file exported from it)
    "shipped": ("runs/go1_walk", "checkpoints/go1_walk.onnx"),
    "shipped-tf-rhc": ("runs/go1_walk_tf_rhc", "checkpoints/go1_walk_tf_rhc.onnx"),
}
FUSED_FORMS = {  # variant -> FusionOptions fields; the first is the product's form
    "fused[contrib/contrib/add]": ("contrib", "contrib", "add"),
    "fused[contrib/contrib/skip]": ("contrib", "contrib", "skip"),
    "fused[matmul/matmul/add]": ("matmul", "matmul", "add"),
    "fused[matmul/contrib/add]": ("matmul", "contrib", "add"),
}
INT8DYN_FORMS = {  # variant -> quantize_dynamic_int8 keywords; the first is the plain form
    "product-int8dyn": {},
    "product-int8dyn[per-channel]": {"per_channel": True},
    "product-int8dyn[reduce-range]": {"reduce_range": True},
    "product-int8dyn[u8-weights]": {"weight_type": "u8"},
    "product-int8dyn[qattention]": {"attention": True},
}


@dataclass
class Variant:
    name: str
    run: Callable[[dict[str, np.ndarray]], np.ndarray]
    lossy: bool = False
    note: str = ""
    samples: list[float] = field(default_factory=list)


# --- models and inputs ------------------------------------------------------------------------
def load_model(name: str, shipped_run: str | None):
    """(policy, config, label, checkpoint file or None, whether the policy carries the
    checkpoint's weights) for a config name, `shipped`, `shipped-tf-rhc` or `run:DIR` (any
    training run directory)."""
    from trainer.config import get_config
    from trainer.export import random_policy
    from trainer.rundir import load_run

    if name in SHIPPED:
        run_dir, checkpoint = SHIPPED[name]
        run_dir = shipped_run if (shipped_run and name == "shipped") else run_dir
    elif name.startswith("run:"):
        run_dir, checkpoint = name[4:], None
    else:
        cfg = get_config(name)
        return random_policy(cfg, seed=0), cfg, f"random init, config {name}", None, False
    if (Path(run_dir) / "last.pt").is_file():
        run = load_run(run_dir)
        label = f"trained run {run_dir} ({run.config.name})"
        checkpoint = Path(checkpoint) if checkpoint else None
        return run.policy.eval(), run.config, label, checkpoint, True
    if checkpoint is None or not Path(checkpoint).is_file():
        raise FileNotFoundError(f"{name}: no {run_dir}/last.pt and no checkpoint file")
    # A fresh clone has the shipped file but no training run: time the file itself
    # (`checkpoint-file`) and every other variant on its architecture, built from the
    # training config the file carries. Cost depends on the shapes, not on the weights.
    cfg = shipped_config(Path(checkpoint))
    label = f"architecture of {checkpoint} (random init: no {run_dir}/last.pt)"
    return random_policy(cfg, seed=0), cfg, label, Path(checkpoint), False


def shipped_config(checkpoint: Path):
    """The `ExperimentConfig` a checkpoint was trained with (its `train_config` metadata)."""
    import json

    import onnx

    from protocol.spaces import ONNX_METADATA_KEY
    from trainer.config import ExperimentConfig

    model = onnx.load(str(checkpoint), load_external_data=False)
    props = {p.key: p.value for p in model.metadata_props}
    if ONNX_METADATA_KEY not in props:
        raise ValueError(f"{checkpoint}: no `{ONNX_METADATA_KEY}` metadata")
    return ExperimentConfig.from_dict(json.loads(props[ONNX_METADATA_KEY])["train_config"])


def make_feeds(
    policy, steps: int, count: int, seed: int = 0, batch: int = 1
) -> list[dict[str, np.ndarray]]:
    """Inputs of `batch` robots uniform over the normalizers' [-1, 1] ranges, standard-normal
    noise."""
    rng = np.random.default_rng(seed)
    mc, norm = policy.config, policy.normalizer

    def raw(n, *shape: int) -> np.ndarray:
        u = rng.uniform(-1.0, 1.0, shape).astype(np.float32)
        return ((u - n.offset.numpy()) / n.scale.numpy()).astype(np.float32)

    return [
        {
            "state_history": raw(norm.state, batch, mc.history, mc.state_dim),
            "action_history": raw(norm.action, batch, mc.history, mc.action_dim),
            "goal_history": raw(norm.goal, batch, mc.history, mc.goal_dim),
            "noise": rng.standard_normal(
                (batch, steps, mc.horizon, mc.action_dim), dtype=np.float32
            ),
        }
        for _ in range(count)
    ]


# --- variants ---------------------------------------------------------------------------------
def _ort_session(model, level: str = "all"):
    import onnxruntime as ort

    from server.engine import GRAPH_OPT_LEVELS

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = GRAPH_OPT_LEVELS[level]
    opts.log_severity_level = 3
    data = model if isinstance(model, bytes) else model.SerializeToString()
    sess = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])
    return lambda feed: sess.run(["actions"], feed)[0]


def torch_variants(policy) -> list[Variant]:
    import torch

    from trainer.scheduler import ddpm_step, sampling_timesteps

    torch.set_num_threads(1)
    policy = policy.eval()

    def eager(feed):
        with torch.inference_mode():
            t = [torch.from_numpy(feed[k]) for k in ("state_history", "action_history")]
            g, z = torch.from_numpy(feed["goal_history"]), torch.from_numpy(feed["noise"])
            return policy.sample(t[0], t[1], g, z).numpy()

    out = [Variant("pytorch-eager", eager, note="baseline: policy.sample, inference_mode")]
    cfg = policy.config
    if policy.is_diffusion and cfg.sampler == "ddpm":
        steps = sampling_timesteps(policy.schedule, "ddpm", policy.schedule.num_train_timesteps)

        def naive(feed):  # the paper code's loop: whole network per denoising step
            with torch.inference_mode():
                s, a, g, z = (torch.from_numpy(feed[k]) for k in feed)
                io, goal = policy._condition(s, a, g)
                x = z[:, 0]
                for j, t in enumerate(steps):
                    k = torch.full((x.shape[0],), t, dtype=torch.long)
                    eps = policy.network(x, k, io, goal)
                    noise = z[:, j + 1] if j + 1 < len(steps) else None
                    x = ddpm_step(eps, t, x, noise, policy.schedule)
                return policy.normalizer.action.unnormalize(x).numpy()

        out.append(Variant("pytorch-eager-naive", naive, note="full forward per step (paper code)"))
    return out


def onnx_variants(
    policy,
    cfg,
    workdir: Path,
    with_lossy: bool,
    names: set[str] | None,
    checkpoint: Path | None,
    batches: tuple[int, ...] = (1,),
):
    """Every ONNX form; exports go to `workdir`."""
    import onnx

    from server.engine import EngineConfig, InferenceEngine
    from trainer.export import export_policy
    from trainer.onnx_optimize import FusionOptions, build_fused_model

    def wanted(name: str) -> bool:
        return names is None or name in names or name.split("[")[0] in names

    sampler, steps = policy.config.sampler, policy.sampling_steps()
    out: list[Variant] = []
    traced = workdir / "traced.onnx"
    if any(wanted(n) for n in ("onnx-traced", "onnx-traced+ortopt", "openvino")):
        export_policy(policy, traced, config=cfg, graph="traced")
    if wanted("onnx-traced"):
        out.append(
            Variant("onnx-traced", _ort_session(traced.read_bytes()), note="previous product")
        )
    if wanted("onnx-traced+ortopt"):
        from onnxruntime.transformers import optimizer

        mc = policy.config
        opt = optimizer.optimize_model(
            str(traced), model_type="bert", num_heads=mc.n_heads, hidden_size=mc.d_model
        )
        out.append(Variant("onnx-traced+ortopt", _ort_session(opt.model), note="ORT transformers"))
    for name, fields in FUSED_FORMS.items():
        if wanted(name):
            model = build_fused_model(policy, sampler, steps, FusionOptions(*fields))
            out.append(Variant(name, _ort_session(model)))
    product = workdir / "product.onnx"
    export_policy(policy, product, config=cfg)
    if wanted("product"):
        engine = InferenceEngine.from_path(product, EngineConfig(providers=("cpu",)))
        out.append(
            Variant(
                "product",
                lambda f: engine.infer(*(f[k] for k in f)),
                note="diffuseloco export → server.engine (fused[contrib/contrib/add])",
            )
        )
    if wanted("product-iree"):
        out += iree_variants(product, workdir, batches)
    if with_lossy and wanted("product-int8w"):
        product_int8 = workdir / "product_int8.onnx"
        export_policy(policy, product_int8, config=cfg, weights="int8")
        engine_int8 = InferenceEngine.from_path(product_int8, EngineConfig(providers=("cpu",)))
        out.append(
            Variant(
                "product-int8w",
                lambda f: engine_int8.infer(*(f[k] for k in f)),
                lossy=True,
                note="diffuseloco export --weights int8 → server.engine (MatMulNBits, block 32)",
            )
        )
    if with_lossy:
        out += lossy_variants(onnx.load(str(product)), traced, wanted)
        out += int8dyn_variants(product, workdir, wanted)
    if checkpoint is not None and checkpoint.is_file() and wanted("checkpoint-file"):
        on_disk = InferenceEngine.from_path(checkpoint, EngineConfig())
        form = on_disk.metadata.get("inference_graph", "traced")
        out.append(
            Variant(
                "checkpoint-file",
                lambda f: on_disk.infer(*(f[k] for k in f)),
                note=f"{checkpoint} as on disk ({form} graph)",
            )
        )
    return out


def iree_variants(product: Path, workdir: Path, batches: tuple[int, ...]) -> list[Variant]:
    """The product file on the engine's IREE backend, every batch size of the run compiled."""
    from server import iree_backend
    from server.engine import EngineConfig, InferenceEngine

    if not iree_backend.available():
        logger.warning("product-iree left out: the iree extra is not installed")
        return []
    config = EngineConfig(
        backend="iree",
        iree_batch_sizes=tuple(sorted({1, *batches})),
        iree_cache_dir=str(workdir / "iree"),
    )
    engine = InferenceEngine.from_path(product, config)
    note = f"diffuseloco export → server.engine, {engine.providers[0]}"
    return [Variant("product-iree", lambda f: engine.infer(*(f[k] for k in f)), note=note)]


def int8dyn_variants(product: Path, workdir: Path, wanted) -> list[Variant]:
    """The product file with 8-bit activations and weights, one variant per setting, each
    through the server's engine like the product."""
    import onnx

    from server.engine import EngineConfig, InferenceEngine
    from trainer.onnx_quantize import quantize_dynamic_int8

    out: list[Variant] = []
    for i, (name, kwargs) in enumerate(INT8DYN_FORMS.items()):
        if wanted(name):
            note = "DynamicQuantizeMatMul per-step, " + (
                ", ".join(f"{k}={v}" for k, v in kwargs.items()) or "per-tensor s8"
            )
            path = workdir / f"product_int8dyn_{i}.onnx"
            onnx.save(quantize_dynamic_int8(onnx.load(str(product)), **kwargs), str(path))
            engine = InferenceEngine.from_path(path, EngineConfig(providers=("cpu",)))
            run = lambda f, engine=engine: engine.infer(*(f[k] for k in f))  # noqa: E731
            out.append(Variant(name, run, lossy=True, note=note))
    return out


def lossy_variants(product_model, traced: Path, wanted) -> list[Variant]:
    out: list[Variant] = []
    if wanted("product-fp16"):
        from onnxruntime.transformers.float16 import convert_float_to_float16

        fp16 = convert_float_to_float16(product_model, keep_io_types=True, disable_shape_infer=True)
        out.append(Variant("product-fp16", _ort_session(fp16), lossy=True, note="fp16 weights"))
    if wanted("product-int4w"):
        from trainer.onnx_quantize import quantize_weights

        note = "MatMulNBits 4-bit per-step weights, block 32, int8 compute"
        int4 = quantize_weights(product_model, bits=4)
        out.append(Variant("product-int4w", _ort_session(int4), lossy=True, note=note))
    if wanted("openvino"):
        try:
            import openvino as ov
        except ImportError:
            return out
        core = ov.Core()
        for precision in ("f32", "bf16"):
            model = core.read_model(str(traced))
            compiled = core.compile_model(
                model,
                "CPU",
                {
                    "INFERENCE_NUM_THREADS": 1,
                    "NUM_STREAMS": 1,
                    "INFERENCE_PRECISION_HINT": precision,
                    "PERFORMANCE_HINT": "LATENCY",
                },
            )
            request = compiled.create_infer_request()

            def run(feed, request=request):
                return next(iter(request.infer(feed).values()))

            out.append(Variant(f"openvino-{precision}", run, precision != "f32", "traced graph"))
    return out


# --- timing -----------------------------------------------------------------------------------
def time_variants(variants: list[Variant], feed, calls: int, warmup: int, rounds: int) -> None:
    per_round = max(1, calls // rounds)
    for _ in range(rounds):
        for v in variants:
            for _ in range(warmup):
                v.run(feed)
            samples = v.samples
            for _ in range(per_round):
                t0 = time.perf_counter()
                v.run(feed)
                samples.append(time.perf_counter() - t0)


def bench_model(name: str, args, workdir: Path) -> tuple[list[dict], dict]:
    policy, cfg, label, checkpoint, same_weights = load_model(name, args.shipped_run)
    names = set(args.variants.split(",")) if args.variants else None
    variants = [v for v in torch_variants(policy) if names is None or v.name in names]
    if not any(v.name == "pytorch-eager" for v in variants):
        variants = torch_variants(policy)[:1] + variants  # the baseline is always measured
    variants += onnx_variants(
        policy, cfg, workdir, not args.no_lossy, names, checkpoint, tuple(args.batches)
    )
    rows = []
    for batch in args.batches:
        rows += bench_batch(name, variants, policy, batch, same_weights, args)
    mc = policy.config
    info = {"label": label, "config": cfg.name, "d_model": mc.d_model, "n_layers": mc.n_layers}
    info.update(sampler=mc.sampler, steps=policy.sampling_steps(), horizon=mc.horizon)
    info["params"] = int(sum(p.numel() for p in policy.network.parameters()))
    info["model_config"] = dataclasses.asdict(mc)
    product = workdir / "product.onnx"
    if product.is_file():
        import onnx

        info["product_nodes"] = len(onnx.load(str(product)).graph.node)
    return rows, info


def bench_batch(name, variants: list[Variant], policy, batch: int, same_weights: bool, args):
    """Rows of every variant at one batch size (the same inputs for all), timed in turn."""
    feeds = make_feeds(policy, policy.sampling_steps(), args.check_inputs, batch=batch)
    reference = [variants[0].run(f) for f in feeds]
    diffs = {
        v.name: max(
            float(np.abs(v.run(f) - r).max()) for f, r in zip(feeds, reference, strict=True)
        )
        for v in variants
    }
    if not same_weights and "checkpoint-file" in diffs:
        diffs["checkpoint-file"] = None  # other weights than the stand-in's: no parity figure
    for v in variants:
        v.samples = []
    time_variants(variants, feeds[0], args.calls, args.warmup, args.rounds)
    eager_ms = summarize_ms(variants[0].samples)["median_ms"]
    rows = []
    for v in variants:
        stats = summarize_ms(v.samples)
        rows.append(
            {
                "model": name,
                "variant": v.name,
                "batch": batch,
                "median_ms": stats["median_ms"],
                "p99_ms": stats["p99_ms"],
                "per_robot_ms": stats["median_ms"] / batch,
                "speedup_vs_eager": eager_ms / stats["median_ms"],
                "max_abs_diff": diffs[v.name],
                "lossy": v.lossy,
                "mean_ms": stats["mean_ms"],
                "min_ms": stats["min_ms"],
                "calls": stats["calls"],
                "note": v.note,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default=",".join(DEFAULT_MODELS))
    parser.add_argument("--calls", type=int, default=300, help="timed calls per variant")
    parser.add_argument("--warmup", type=int, default=20, help="untimed calls before each block")
    parser.add_argument("--rounds", type=int, default=3, help="timing blocks per variant")
    parser.add_argument("--variants", default=None, help="comma list (default: all)")
    parser.add_argument("--no-lossy", action="store_true", help="skip fp16/int8/int4/OpenVINO")
    parser.add_argument("--no-roofline", action="store_true")
    parser.add_argument("--check-inputs", type=int, default=4, help="inputs for max_abs_diff")
    parser.add_argument("--shipped-run", default=None, help="run dir of the shipped checkpoint")
    parser.add_argument(
        "--batches",
        type=lambda text: [int(b) for b in text.split(",") if b],
        default=[1],
        help="comma list of batch sizes (robots per call), each timed for every variant",
    )
    parser.add_argument("--json", default=None, help="write results here")
    args = parser.parse_args(argv)
    if not args.batches or min(args.batches) < 1:
        parser.error(f"`--batches` must list batch sizes >= 1. Got {args.batches}.")
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    machine = machine_info()
    if machine["loadavg_start"][0] > 1.5:
        logger.warning("load average %s: other work shares the CPU", machine["loadavg_start"])
    results, models = [], {}
    with tempfile.TemporaryDirectory(prefix="dl-bench-") as tmp:
        for name in [m for m in args.models.split(",") if m]:
            rows, models[name] = bench_model(name, args, Path(tmp) / name.replace("/", "_"))
            results += rows
            for batch in args.batches:
                print(f"\n### {name} ({models[name]['label']}), batch {batch}, one thread\n")
                print(markdown_table([r for r in rows if r["batch"] == batch], COLUMNS))
    out = {"results": results, "models": models, "settings": vars(args)}
    if not args.no_roofline:
        out["roofline"] = roofline(models, results, args.batches)
    out["machine"] = finish_machine_info(machine)
    write_json(args.json, out)
    return out


COLUMNS = [
    ("variant", "variant", "s"),
    ("median_ms", "median ms", ".3f"),
    ("p99_ms", "p99 ms", ".3f"),
    ("per_robot_ms", "ms per robot", ".3f"),
    ("speedup_vs_eager", "× eager", ".1f"),
    ("max_abs_diff", "max |Δa| rad", ".1e"),
    ("lossy", "lossy", ""),
]


def roofline(models: dict[str, dict], results: list[dict], batches: list[int]) -> dict:
    from bench import roofline as rf
    from trainer.config import ModelConfig

    cfgs = {name: ModelConfig(**info["model_config"]) for name, info in models.items()}
    nodes = {
        name: info["product_nodes"] for name, info in models.items() if "product_nodes" in info
    }
    measured = rf.measure(cfgs, nodes)

    def product_ms(name: str, batch: int) -> float | None:
        return next(
            (
                r["median_ms"]
                for r in results
                if (r["model"], r["variant"], r["batch"]) == (name, "product", batch)
            ),
            None,
        )

    print("\n### roofline (batch 1, one thread)\n")
    for name in cfgs:
        measured[name]["product_median_ms"] = product_ms(name, 1)
        print("- " + rf.line(name, measured[name], product_ms(name, 1)))
    for batch in (b for b in batches if b > 1):
        print(f"\n### roofline (batch {batch}, one thread)\n")
        for name, model_cfg in cfgs.items():
            floors = rf.batch_floors(measured[name], model_cfg, batch)
            floors["product_median_ms"] = product_ms(name, batch)
            measured[name].setdefault("batches", {})[str(batch)] = floors
            print("- " + rf.batch_line(name, floors))
    return measured


if __name__ == "__main__":
    main()
