"""Where 8-bit activations and weights go on this CPU (issue 15): AMX, kernel rates, op shares.

    .venv/bin/python bench/int8_probe.py --json bench/results/int8_probe.json
    .venv/bin/python bench/int8_probe.py --models tiny --runs 5        # smoke

One thread throughout. Three measurements, each printed and written to the JSON:

1. whether MLAS switched AMX on: Linux grants a process the AMX tile state (XTILEDATA, bit 18 of
   `arch_prctl(ARCH_GET_XCOMP_PERM)`) only after it asks, and MLAS asks while it initialises
   when CPUID reports AMX; the bit is read before and after `import onnxruntime`;
2. kernel time per node (ORT's profiler, so no `run` overhead) of fp32 `Gemm`,
   `DynamicQuantizeMatMul` (what `quantize_dynamic_int8` becomes after ORT's fusion: quantize the
   activation, then the QGEMM) with s8 and u8 weights, `MatMulInteger` on an input already in u8
   (the QGEMM alone) and `DynamicQuantizeLinear` alone, at 1024³ and at the shipped DDPM's own
   shapes (rows = 4 × batch; 64→64, 64→256, 256→64);
3. kernel time per call by op type of the product graph and its `quantize_dynamic_int8` form at
   each batch size, and the bound that follows: the call's time without any GEMM at all.
"""

from __future__ import annotations

import ctypes
import platform


def xtiledata_granted() -> bool | None:
    """Whether this process holds the AMX tile-data permission (None: not Linux x86-64)."""
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        return None
    libc = ctypes.CDLL(None, use_errno=True)
    mask = ctypes.c_uint64(0)
    arch_prctl, get_xcomp_perm = 158, 0x1022
    if libc.syscall(arch_prctl, get_xcomp_perm, ctypes.byref(mask)) != 0:
        return None
    return bool(mask.value >> 18 & 1)


AMX_BEFORE_ORT = xtiledata_granted()  # before anything imports onnxruntime

import argparse  # noqa: E402
import collections  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from bench._common import (  # noqa: E402
    finish_machine_info,
    machine_info,
    single_thread_env,
    write_json,
)

single_thread_env()

import numpy as np  # noqa: E402
import onnxruntime as ort  # noqa: E402

AMX_AFTER_ORT = xtiledata_granted()
MS = "com.microsoft"
KERNELS = ("fp32-gemm", "dqmm-s8", "dqmm-u8", "matmulinteger-u8s8", "dynamicquantizelinear")


def _session(model, profile_dir: str | None = None):
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.log_severity_level = 3
    if profile_dir:
        opts.enable_profiling = True
        opts.profile_file_prefix = str(Path(profile_dir) / "prof")
    data = model if isinstance(model, bytes) else model.SerializeToString()
    return ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])


def profile_nodes(model, feed: dict, runs: int, warmup: int = 5):
    """Kernel µs of every node over `runs` calls after `warmup`: ({node: [µs per call]},
    {node: op type})."""
    with tempfile.TemporaryDirectory() as tmp:
        sess = _session(model, tmp)
        for _ in range(warmup + runs):
            sess.run(None, feed)
        events = json.loads(Path(sess.end_profiling()).read_text())
    times: dict[str, list[float]] = collections.defaultdict(list)
    optype: dict[str, str] = {}
    for e in events:
        if e.get("cat") == "Node" and e["name"].endswith("_kernel_time"):
            name = e["name"][: -len("_kernel_time")]
            times[name].append(float(e["dur"]))
            optype[name] = e["args"]["op_name"]
    return {name: ts[-runs:] for name, ts in times.items()}, optype


# --- 2. kernel rates ----------------------------------------------------------------------------
def kernel_model(kind: str, rows: int, shapes: list[tuple[int, int]], copies: int):
    """Independent nodes of one kind reading graph inputs x<K> (rows, K): `copies` per shape."""
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(0)
    nodes, inits, outs = [], [], []
    in_type = TensorProto.UINT8 if kind == "matmulinteger-u8s8" else TensorProto.FLOAT
    ks = sorted({k for k, _ in shapes})
    inputs = [helper.make_tensor_value_info(f"x{k}", in_type, [rows, k]) for k in ks]
    if kind == "dynamicquantizelinear":  # the quantize step alone: one per input width
        shapes = [(k, k) for k in ks]
    for k, n in shapes:
        w = rng.standard_normal((k, n)).astype(np.float32) * 0.1
        tag = f"{k}x{n}"
        if kind == "fp32-gemm":
            inits += [
                numpy_helper.from_array(w, f"w{tag}"),
                numpy_helper.from_array(w[0], f"b{tag}"),
            ]
        elif kind.startswith("dqmm"):
            scale = np.float32(np.abs(w).max() / 127)
            if kind == "dqmm-s8":
                wq, zp = np.round(w / scale).astype(np.int8), np.int8(0)
            else:
                wq, zp = (np.round(w / scale) + 128).astype(np.uint8), np.uint8(128)
            inits += [
                numpy_helper.from_array(wq, f"w{tag}"),
                numpy_helper.from_array(np.array(scale, np.float32), f"s{tag}"),
                numpy_helper.from_array(np.array(zp), f"z{tag}"),
                numpy_helper.from_array(w[0], f"b{tag}"),
            ]
        elif kind == "matmulinteger-u8s8":
            wq = rng.integers(-127, 128, (k, n)).astype(np.int8)
            inits += [
                numpy_helper.from_array(wq, f"w{tag}"),
                numpy_helper.from_array(np.array(128, np.uint8), f"z{tag}"),
            ]
        for c in range(copies):
            name = f"{kind}_{tag}_{c}"
            if kind == "fp32-gemm":
                nodes.append(
                    helper.make_node("Gemm", [f"x{k}", f"w{tag}", f"b{tag}"], [name], name)
                )
            elif kind.startswith("dqmm"):
                ins = [f"x{k}", f"w{tag}", f"s{tag}", f"z{tag}", f"b{tag}"]
                nodes.append(
                    helper.make_node("DynamicQuantizeMatMul", ins, [name], name, domain=MS)
                )
            elif kind == "matmulinteger-u8s8":
                ins = [f"x{k}", f"w{tag}", f"z{tag}"]
                nodes.append(helper.make_node("MatMulInteger", ins, [name], name))
            else:  # DynamicQuantizeLinear of the (rows, k) input
                outs_q = [name, name + "_s", name + "_z"]
                nodes.append(helper.make_node("DynamicQuantizeLinear", [f"x{k}"], outs_q, name))
                outs += [
                    helper.make_tensor_value_info(name, TensorProto.UINT8, [rows, k]),
                    helper.make_tensor_value_info(outs_q[1], TensorProto.FLOAT, []),
                    helper.make_tensor_value_info(outs_q[2], TensorProto.UINT8, []),
                ]
                continue
            out_type = TensorProto.INT32 if kind == "matmulinteger-u8s8" else TensorProto.FLOAT
            outs.append(helper.make_tensor_value_info(name, out_type, [rows, n]))
    graph = helper.make_graph(nodes, kind, inputs, outs, inits)
    model = helper.make_model(
        graph, opset_imports=[helper.make_opsetid("", 17), helper.make_opsetid(MS, 1)]
    )
    model.ir_version = 8
    feed = {}
    for k in ks:
        x = rng.standard_normal((rows, k)).astype(np.float32)
        feed[f"x{k}"] = rng.integers(0, 256, (rows, k)).astype(np.uint8) if in_type == 2 else x
    return model, feed


def kernel_rates(rows_list: list[int], d: int, ffn: int, runs: int) -> list[dict]:
    """Kernel µs per node (median over the calls of each copy, mean over the copies: the
    profiler counts whole µs) and G(I)OP/s, per kind, rows and shape (n is None for DynamicQuantizeLinear, which only reads the (rows, k) input)."""
    out = []
    cases = [(1024, [(1024, 1024)], 1)] + [
        (rows, [(d, d), (d, ffn * d), (ffn * d, d)], 10) for rows in rows_list
    ]
    for rows, shapes, copies in cases:
        for kind in KERNELS:
            model, feed = kernel_model(kind, rows, shapes, copies)
            times, _ = profile_nodes(model, feed, runs if rows < 1024 else max(5, runs // 3))
            for k, n in (
                [(k, k) for k in sorted({k for k, _ in shapes})] if kind == KERNELS[-1] else shapes
            ):
                tag = f"{k}x{n}"
                medians = [  # per node over the calls (robust to preemption), then mean over copies
                    np.median(ts) for name, ts in times.items() if name.startswith(f"{kind}_{tag}_")
                ]
                us = float(np.mean(medians))
                if kind == KERNELS[-1]:
                    out.append(
                        {"kind": kind, "rows": rows, "k": k, "n": None, "us": us, "gops": None}
                    )
                else:
                    rate = 2 * rows * k * n / us / 1e3
                    out.append({"kind": kind, "rows": rows, "k": k, "n": n, "us": us, "gops": rate})
    return out


# --- 3. op shares in the real graphs ------------------------------------------------------------
def op_shares(model, feed: dict, runs: int) -> dict[str, dict]:
    """{op type: {"ms": kernel ms per call, "nodes": nodes per call}} plus "_total"."""
    times, optype = profile_nodes(model, feed, runs)
    per_op: dict[str, dict] = collections.defaultdict(lambda: {"ms": 0.0, "nodes": 0})
    for name, ts in times.items():
        op = optype[name]
        per_op[op]["ms"] += float(np.sum(ts)) / runs / 1e3
        per_op[op]["nodes"] += round(len(ts) / runs)
    total = sum(v["ms"] for v in per_op.values())
    out = dict(sorted(per_op.items(), key=lambda kv: -kv[1]["ms"]))
    out["_total"] = {"ms": total, "nodes": sum(v["nodes"] for v in per_op.values())}
    return out


GEMM_OPS = ("Gemm", "MatMul", "DynamicQuantizeMatMul", "MatMulInteger", "MatMulIntegerToFloat")


def graph_shares(model_name: str, shipped_run: str | None, batches: list[int], runs: int):
    from bench.inference import load_model, make_feeds
    from trainer.onnx_optimize import build_fused_model
    from trainer.onnx_quantize import quantize_dynamic_int8

    policy, _, label, _, _ = load_model(model_name, shipped_run)
    steps = policy.sampling_steps()
    fp32 = build_fused_model(policy, policy.config.sampler, steps)
    forms = {"product (fp32)": fp32, "product-int8dyn": quantize_dynamic_int8(fp32)}
    result: dict = {"label": label, "batches": {}}
    for batch in batches:
        feed = make_feeds(policy, steps, 1, batch=batch)[0]
        row = {}
        for form, model in forms.items():
            shares = op_shares(model, feed, runs)
            gemm = sum(v["ms"] for op, v in shares.items() if op in GEMM_OPS)
            row[form] = {
                "ops": shares,
                "gemm_ms": gemm,
                "non_gemm_ms": shares["_total"]["ms"] - gemm,
            }
        result["batches"][str(batch)] = row
    return result, policy.config


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="shipped")
    parser.add_argument("--shipped-run", default=None, help="run dir of the shipped checkpoint")
    parser.add_argument("--batches", default="1,32")
    parser.add_argument("--runs", type=int, default=30, help="profiled calls per graph")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    batches = [int(b) for b in args.batches.split(",") if b]
    machine = machine_info()
    out: dict = {
        "amx": {"xtiledata_before_ort": AMX_BEFORE_ORT, "xtiledata_after_ort": AMX_AFTER_ORT},
        "models": {},
        "settings": vars(args),
    }
    print(
        f"AMX tile data granted: before import onnxruntime {AMX_BEFORE_ORT}, "
        f"after {AMX_AFTER_ORT} (onnxruntime {ort.__version__})"
    )
    for name in [m for m in args.models.split(",") if m]:
        shares, cfg = graph_shares(name, args.shipped_run, batches, args.runs)
        print(f"\n### {name} ({shares['label']}): kernel ms per call by op type\n")
        for batch, row in shares["batches"].items():
            for form, r in row.items():
                top = ", ".join(
                    f"{op} {v['ms']:.2f} ({v['nodes']})"
                    for op, v in list(r["ops"].items())[:6]
                    if op != "_total"
                )
                print(
                    f"- batch {batch}, {form}: total {r['ops']['_total']['ms']:.2f} ms, GEMMs "
                    f"{r['gemm_ms']:.2f}, the rest {r['non_gemm_ms']:.2f}; {top}"
                )
        rows = [cfg.horizon * b for b in batches]  # query rows per call
        rates = kernel_rates(rows, cfg.d_model, cfg.ffn_mult, args.runs)
        print(f"\n### {name}: kernel µs per node (G(I)OP/s)\n")
        for r in rates:
            rate = "" if r["gops"] is None else f" ({r['gops']:.0f})"
            shape = f"{r['k']:5d}→{r['n']:<5d}" if r["n"] else f"{r['k']:5d} wide "
            print(f"- {r['kind']:22s} rows {r['rows']:5d} {shape} {r['us']:8.1f} µs{rate}")
        out["models"][name] = {"graph": shares, "kernels": rates}
    out["machine"] = finish_machine_info(machine)
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
