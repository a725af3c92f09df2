"""IREE against ONNX Runtime on the same ONNX function, one thread (issue 15's compiler question).

    .venv/bin/pip install iree-base-compiler==3.13.0 iree-base-runtime==3.13.0
    .venv/bin/python bench/iree_probe.py --models shipped,walk,five-skill --batches 1,32

For each model (the same random-init policies as bench/inference.py: `walk`, `five-skill`, and
`shipped` = the architecture in checkpoints/go1_walk.onnx's metadata) and batch size it builds
the fused graph with standard attention (`FusionOptions("matmul", "matmul")`), rewrites its two
remaining com.microsoft ops into standard ONNX (IREE's importer has no contrib domain), pins the
batch dimension, imports it with `iree-import-onnx`, compiles it for `llvm-cpu` (host CPU) under
each flag set in FLAG_SETS and runs it on the `local-sync` driver (one thread, no task pool).
ONNX Runtime runs the product graph (contrib attention) and the same standard graph, one thread.
All forms are timed in turn, in blocks, on the same inputs; max_abs_diff is against ORT's product
form on those inputs (the noise is a graph input, so fp32 forms must agree to rounding).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from bench._common import machine_info, markdown_table, single_thread_env, summarize_ms, write_json

single_thread_env()

import numpy as np  # noqa: E402

BASE_FLAGS = ("--iree-hal-target-device=local", "--iree-hal-local-target-device-backends=llvm-cpu")
BASE_FLAGS += ("--iree-llvmcpu-target-cpu=host",)
FLAG_SETS: dict[str, tuple[str, ...]] = {
    "O2": ("--iree-opt-level=O2",),
    "O3+dt+uk": (
        "--iree-opt-level=O3",
        "--iree-opt-data-tiling",
        "--iree-llvmcpu-enable-ukernels=all",
    ),
    "O3+dt+uk+aggr": (
        "--iree-opt-level=O3",
        "--iree-opt-data-tiling",
        "--iree-llvmcpu-enable-ukernels=all",
        "--iree-dispatch-creation-enable-aggressive-fusion",
    ),
}


@dataclass
class Form:
    """One way of running the function: a callable on the feed dict and its timings."""

    name: str
    run: object
    note: str = ""
    compile_s: float | None = None
    samples: list[float] = field(default_factory=list)


def standard_onnx(model, batch: int):
    """The fused graph with only default-domain ops and a fixed batch: FusedMatMul(transB) ->
    Transpose + MatMul, com.microsoft Gelu -> the erf form (exactly what ORT's kernel computes)."""
    import onnx
    from onnx import helper, numpy_helper

    graph = model.graph
    nodes, extra_inits = [], []
    half, root2 = "std_half", "std_sqrt2"
    extra_inits += [
        numpy_helper.from_array(np.asarray(0.5, np.float32), half),
        numpy_helper.from_array(np.asarray(np.sqrt(2.0), np.float32), root2),
        numpy_helper.from_array(np.asarray(1.0, np.float32), "std_one"),
    ]
    for node in graph.node:
        if node.domain != "com.microsoft":
            nodes.append(node)
            continue
        attrs = {a.name: helper.get_attribute_value(a) for a in node.attribute}
        if node.op_type == "FusedMatMul":
            unsupported = {k for k, v in attrs.items() if k != "transB" and v not in (0, 1.0)}
            if unsupported or attrs.get("transB", 0) != 1:
                raise ValueError(f"{node.name}: FusedMatMul with {attrs} is not rewritten")
            kt = f"{node.name}_kt"
            nodes.append(helper.make_node("Transpose", [node.input[1]], [kt], perm=[0, 1, 3, 2]))
            nodes.append(helper.make_node("MatMul", [node.input[0], kt], list(node.output)))
        elif node.op_type == "Gelu":
            x, (y,) = node.input[0], node.output
            s = [f"{node.name}_{i}" for i in range(4)]
            nodes += [
                helper.make_node("Div", [x, root2], [s[0]]),
                helper.make_node("Erf", [s[0]], [s[1]]),
                helper.make_node("Add", [s[1], "std_one"], [s[2]]),
                helper.make_node("Mul", [x, s[2]], [s[3]]),
                helper.make_node("Mul", [s[3], half], [y]),
            ]
        else:
            raise ValueError(f"no standard rewrite for com.microsoft {node.op_type}")
    del graph.node[:]
    graph.node.extend(nodes)
    graph.initializer.extend(extra_inits)
    for value in [*graph.input, *graph.output]:
        value.type.tensor_type.shape.dim[0].dim_value = batch
    kept = [o for o in model.opset_import if o.domain != "com.microsoft"]
    del model.opset_import[:]
    model.opset_import.extend(kept)
    onnx.checker.check_model(model)
    return model


def compile_iree(model, workdir: Path, flags: tuple[str, ...]) -> tuple[bytes, float]:
    """(vmfb bytes, import + compile seconds) of an ONNX model."""
    import onnx

    onnx_path, mlir, vmfb = (workdir / f"model.{ext}" for ext in ("onnx", "mlir", "vmfb"))
    onnx.save(model, str(onnx_path))
    started = time.perf_counter()
    tools = Path(sys.executable).parent
    subprocess.run([str(tools / "iree-import-onnx"), str(onnx_path), "-o", str(mlir)], check=True)
    cmd = [str(tools / "iree-compile"), str(mlir), *BASE_FLAGS, *flags, "-o", str(vmfb)]
    subprocess.run(cmd, check=True)
    return vmfb.read_bytes(), time.perf_counter() - started


def iree_runner(vmfb: bytes, input_names: list[str]):
    """A callable feed -> actions on IREE's single-threaded `local-sync` driver."""
    import iree.runtime as ireert

    config = ireert.Config("local-sync")
    ctx = ireert.SystemContext(config=config)
    ctx.add_vm_module(ireert.VmModule.copy_buffer(ctx.instance, vmfb))
    module = next(m for name, m in ctx.modules.items() if name not in ("hal",))
    # The importer names the function after the ONNX graph; `$async` and `__init` are IREE's own.
    names = [n for n in module.vm_module.function_names if "$" not in n and not n.startswith("__")]
    entry = module[names[0]]

    def run(feed):
        return np.asarray(entry(*(feed[k] for k in input_names)))

    return run


def ort_runner(model):
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.log_severity_level = 3
    sess = ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])
    return lambda feed: sess.run(["actions"], feed)[0]


def probe_model(name: str, batches: list[int], flag_sets: list[str], args) -> list[dict]:
    import onnx

    from bench.inference import load_model, make_feeds, time_variants
    from protocol.spaces import ONNX_INPUTS
    from trainer.onnx_optimize import FusionOptions, build_fused_model

    policy, _cfg, label, _ckpt, _same = load_model(name, None)
    sampler, steps = policy.config.sampler, policy.sampling_steps()
    product = build_fused_model(policy, sampler, steps)
    matmul = build_fused_model(policy, sampler, steps, FusionOptions("matmul", "matmul"))
    rows = []
    for batch in batches:
        forms = [
            Form("ort-product", ort_runner(product), "fused[contrib/contrib/add], ORT"),
            Form("ort-matmul", ort_runner(matmul), "fused[matmul/matmul/add], ORT"),
        ]
        std = standard_onnx(onnx.load_from_string(matmul.SerializeToString()), batch)
        forms.append(Form("ort-standard", ort_runner(std), "the graph IREE compiles, on ORT"))
        for flag_name in flag_sets:
            with tempfile.TemporaryDirectory(prefix="iree-probe-") as tmp:
                vmfb, seconds = compile_iree(std, Path(tmp), FLAG_SETS[flag_name])
            note = " ".join(FLAG_SETS[flag_name])
            forms.append(Form(f"iree[{flag_name}]", iree_runner(vmfb, list(ONNX_INPUTS)), note))
            forms[-1].compile_s = seconds
            print(f"{name} batch {batch} {flag_name}: compiled in {seconds:.1f} s", flush=True)
        feeds = make_feeds(policy, steps, args.check_inputs, batch=batch)
        reference = [forms[0].run(f) for f in feeds]
        diffs = {
            f.name: max(float(np.abs(f.run(x) - r).max()) for x, r in zip(feeds, reference))
            for f in forms
        }
        time_variants(forms, feeds[0], args.calls, args.warmup, args.rounds)
        base = summarize_ms(forms[0].samples)["median_ms"]
        for f in forms:
            stats = summarize_ms(f.samples)
            rows.append(
                {
                    "model": name,
                    "label": label,
                    "batch": batch,
                    "form": f.name,
                    "median_ms": stats["median_ms"],
                    "p99_ms": stats["p99_ms"],
                    "per_robot_ms": stats["median_ms"] / batch,
                    "vs_ort_product": stats["median_ms"] / base,
                    "max_abs_diff": diffs[f.name],
                    "compile_s": f.compile_s,
                    "note": f.note,
                }
            )
        print(f"\n### {name} ({label}), batch {batch}, one thread\n")
        print(markdown_table([r for r in rows if r["batch"] == batch], COLUMNS), flush=True)
    return rows


COLUMNS = [
    ("form", "form", "s"),
    ("median_ms", "median ms", ".3f"),
    ("p99_ms", "p99 ms", ".3f"),
    ("per_robot_ms", "ms per robot", ".3f"),
    ("vs_ort_product", "÷ ORT product", ".2f"),
    ("max_abs_diff", "max |Δa| rad", ".1e"),
    ("compile_s", "compile s", ".1f"),
]


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="shipped,walk,five-skill")
    parser.add_argument("--batches", default="1,32")
    parser.add_argument("--flags", default=",".join(FLAG_SETS), help="names in FLAG_SETS")
    parser.add_argument("--calls", type=int, default=150)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--check-inputs", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    batches = [int(b) for b in args.batches.split(",") if b]
    machine = machine_info()
    rows = []
    for name in [m for m in args.models.split(",") if m]:
        rows += probe_model(name, batches, [f for f in args.flags.split(",") if f], args)
    out = {"results": rows, "settings": vars(args), "machine": machine}
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
