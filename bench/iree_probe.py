"""IREE against ONNX Runtime on the same ONNX function, one thread (issue 15's compiler question).

    .venv/bin/pip install -e .[iree]    # iree-base-compiler, iree-base-runtime 3.13.0
    .venv/bin/python bench/iree_probe.py --models shipped,walk,five-skill --batches 1,32

For each model (the same random-init policies as bench/inference.py: `walk`, `five-skill`, and
`shipped` = the architecture in checkpoints/go1_walk.onnx's metadata) and batch size, the product
graph (`trainer.onnx_optimize`, contrib attention) is rewritten into standard ONNX
(`server.onnx_standard`: IREE's importer has no com.microsoft domain), its batch pinned, imported
with `iree-import-onnx`, compiled for `llvm-cpu` on the host CPU under each flag set in FLAG_SETS
and run on the `local-sync` driver (the calling thread, no task pool); `server.iree_backend` does
the same with its one chosen set. ONNX Runtime runs the product graph, the fused graph with
MatMul attention (`FusionOptions("matmul", "matmul")`) and the standard rewrite, one thread.
All forms are timed in turn, in blocks, on the same inputs; max_abs_diff is against ORT's product
form on those inputs (the noise is a graph input, so fp32 forms agree to rounding). The served
form is `bench/inference.py`'s `product-iree` row; this script is for choosing flags.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

from bench._common import machine_info, markdown_table, single_thread_env, summarize_ms, write_json

single_thread_env()

import numpy as np  # noqa: E402

from protocol.spaces import ONNX_INPUTS  # noqa: E402
from server.iree_backend import (  # noqa: E402
    TARGET_FLAGS,
    compile_module,
    entry_point,
    standard_model_at_batch,
)

# Each set adds its optimization flags to the served form's target flags.
FLAG_SETS: dict[str, tuple[str, ...]] = {
    "O2": ("--iree-opt-level=O2",),
    "O3": ("--iree-opt-level=O3",),
    "O3+dt": ("--iree-opt-level=O3", "--iree-opt-data-tiling"),
    "O2+aggr": ("--iree-opt-level=O2", "--iree-dispatch-creation-enable-aggressive-fusion"),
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


def iree_runner(vmfb: bytes):
    entry = entry_point(vmfb)
    return lambda feed: np.asarray(entry(*(feed[k] for k in ONNX_INPUTS)))


def probe_model(name: str, batches: list[int], flag_sets: list[str], args) -> list[dict]:

    from bench.inference import _ort_session, load_model, make_feeds, time_variants
    from trainer.onnx_optimize import FusionOptions, build_fused_model

    policy, _cfg, label, _ckpt, _same = load_model(name, None)
    sampler, steps = policy.config.sampler, policy.sampling_steps()
    product = build_fused_model(policy, sampler, steps)
    matmul = build_fused_model(policy, sampler, steps, FusionOptions("matmul", "matmul"))
    data = product.SerializeToString()
    dynamic = None
    if args.dynamic_batch:  # one module for every batch size, against one per size
        started = time.perf_counter()
        dynamic = compile_module(data, None, TARGET_FLAGS + FLAG_SETS["O2"])
        dynamic_s = time.perf_counter() - started
    rows = []
    for batch in batches:
        forms = [
            Form("ort-product", _ort_session(product), "fused[contrib/contrib/add], ORT"),
            Form("ort-matmul", _ort_session(matmul), "fused[matmul/matmul/add], ORT"),
        ]
        std = standard_model_at_batch(data, batch)
        forms.append(Form("ort-standard", _ort_session(std), "the graph IREE compiles, on ORT"))
        for flag_name in flag_sets:
            started = time.perf_counter()
            vmfb = compile_module(data, batch, TARGET_FLAGS + FLAG_SETS[flag_name])
            seconds = time.perf_counter() - started
            note = " ".join(FLAG_SETS[flag_name])
            forms.append(Form(f"iree[{flag_name}]", iree_runner(vmfb), note, seconds))
            print(f"{name} batch {batch} {flag_name}: compiled in {seconds:.1f} s", flush=True)
        if dynamic is not None:
            note = "O2, batch dimension left dynamic"
            forms.append(Form("iree[O2,dynamic]", iree_runner(dynamic), note, dynamic_s))
        feeds = make_feeds(policy, steps, args.check_inputs, batch=batch)
        reference = [forms[0].run(f) for f in feeds]
        diffs = {
            f.name: max(
                float(np.abs(f.run(x) - r).max()) for x, r in zip(feeds, reference, strict=True)
            )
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
    parser.add_argument("--dynamic-batch", action="store_true", help="also a dynamic-batch module")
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
