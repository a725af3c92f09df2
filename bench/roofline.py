"""Roofline of one control step (one inference call: S denoising steps) at batch 1, one thread.

    .venv/bin/python bench/roofline.py --models walk,five-skill,small [--json OUT]

Arithmetic and weight traffic are counted from the config for the product's (fused) graph:
the condition encoders and memory K/V once per call, then per denoising step the action
embedding, M decoder layers (QKV, attention, output, cross-attention query and output, FFN) and
the head; the timestep-token MLP is precomputed at export and costs nothing at run time. Every
weight matrix of a step is read once per step (batch 1 has 4 rows per matrix, so nothing is
reused across steps unless the weights fit in L2).

Measured here with numpy on one thread: sgemm GFLOP/s (1024³, the peak) and at the model's own
shape (4 rows), and the read bandwidth of an sgemv streaming a working set the size of the
model's weights (L2, L3 or DRAM, whichever holds that size). Floors: FLOPs / rate and weight
bytes / bandwidth; `inference.py` prints them next to the measured product time, with a third,
the dispatch floor: the product graph's node count × what ONNX Runtime spends on a node that
does almost nothing (a chain of Adds, `ort_node_us`).
"""

from __future__ import annotations

import argparse
import time

from bench._common import single_thread_env, write_json

single_thread_env()

import numpy as np  # noqa: E402

F32 = 4  # bytes


def arithmetic(model_cfg, steps: int | None = None) -> dict[str, float]:
    """FLOPs and weight bytes per call of the fused graph, batch 1 (multiply-add = 2 FLOPs)."""
    c = model_cfg
    d, layers, n, h = c.d_model, c.n_layers, c.horizon, c.history
    ffn, mem = c.ffn_mult * c.d_model, 1 + 2 * h
    s = steps or c.sampling_steps
    if c.objective == "regression" or c.sampler == "none":
        s = 1
    cond_w = (c.state_dim + c.action_dim) * d + d * d + c.goal_dim * d + d * d + layers * 2 * d * d
    cond_flops = 2 * h * ((c.state_dim + c.action_dim) * d + d * d + c.goal_dim * d + d * d)
    cond_flops += 2 * (2 * h) * d * (layers * 2 * d)
    layer_w = 3 * d * d + d * d + d * d + d * d + 2 * d * ffn
    step_w = c.action_dim * d + layers * layer_w + d * c.action_dim
    attn = 4 * n * n * d + 4 * n * mem * d  # scores + weighted sum, self and cross
    step_flops = 2 * n * step_w + layers * attn
    return {
        "steps": s,
        "flops_per_call": float(cond_flops + s * step_flops),
        "weight_bytes_per_step": float(step_w * F32),
        "weight_bytes_per_call": float((cond_w + s * step_w) * F32),
        "unique_weight_bytes": float((cond_w + step_w) * F32),
    }


def _best(fn, repeats: int, inner: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        best = min(best, (time.perf_counter() - t0) / inner)
    return best


def sgemm_gflops(m: int = 1024, k: int = 1024, n: int = 1024, repeats: int = 5) -> float:
    """numpy float32 matmul rate for (m, k) @ (k, n), best of `repeats`."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((m, k), dtype=np.float32)
    b = rng.standard_normal((k, n), dtype=np.float32)
    inner = max(1, int(2e8 // (2 * m * k * n)))
    return 2 * m * k * n / _best(lambda: a @ b, repeats, inner) / 1e9


def stream_gbps(working_set_bytes: float, repeats: int = 5) -> float:
    """Read bandwidth of an sgemv over a matrix of `working_set_bytes` (after one warm pass)."""
    cols = 1024
    rows = max(16, int(working_set_bytes // (cols * F32)))
    a = np.ones((rows, cols), np.float32)
    x = np.ones(cols, np.float32)
    inner = max(1, int(2e8 // a.nbytes))
    return a.nbytes / _best(lambda: a @ x, repeats, inner) / 1e9


def ort_node_us(width: int, nodes: int = 400, repeats: int = 5) -> float:
    """ONNX Runtime's cost per node on one thread when the node does almost nothing: a chain
    of `nodes` Add nodes over a (4, width) tensor, best of `repeats`, minus one 1-node run."""
    import onnxruntime as ort
    from onnx import TensorProto, helper

    def session(count: int):
        x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [4, width])
        y = helper.make_tensor_value_info(f"t{count}", TensorProto.FLOAT, [4, width])
        chain = [
            helper.make_node("Add", [f"t{i}" if i else "x", "x"], [f"t{i + 1}"])
            for i in range(count)
        ]
        model = helper.make_model(
            helper.make_graph(chain, "chain", [x], [y]), opset_imports=[helper.make_opsetid("", 17)]
        )
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = opts.inter_op_num_threads = 1
        # No optimizer: it would fold or fuse the chain, and the point is one kernel per node.
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
        return ort.InferenceSession(
            model.SerializeToString(), opts, providers=["CPUExecutionProvider"]
        )

    feed = {"x": np.ones((4, width), np.float32)}
    long, short = session(nodes), session(1)
    t_long = _best(lambda: long.run(None, feed), repeats, 50)
    t_short = _best(lambda: short.run(None, feed), repeats, 50)
    return (t_long - t_short) / (nodes - 1) * 1e6


def measure(
    models: dict[str, object], nodes_per_call: dict[str, int] | None = None
) -> dict[str, dict]:
    """Per model: arithmetic + the measured ceilings at that model's sizes. With the product
    graph's node count per model, also a dispatch floor: nodes × ORT's cost of a near-empty node."""
    peak = sgemm_gflops()
    out: dict[str, dict] = {"_machine": {"sgemm_peak_gflops": peak}}
    nodes_per_call = nodes_per_call or {}
    for name, model_cfg in models.items():
        a = arithmetic(model_cfg)
        d = model_cfg.d_model
        m4 = sgemm_gflops(4 * 1, d, model_cfg.ffn_mult * d, repeats=5)
        bw = stream_gbps(a["unique_weight_bytes"])
        a.update(
            sgemm_peak_gflops=peak,
            sgemm_4row_gflops=m4,
            stream_gbps=bw,
            arithmetic_floor_ms=a["flops_per_call"] / peak / 1e6,
            memory_floor_ms=a["weight_bytes_per_call"] / bw / 1e6,
        )
        if name in nodes_per_call:
            per_node = ort_node_us(d)
            a.update(
                product_nodes=nodes_per_call[name],
                ort_node_us=per_node,
                dispatch_floor_ms=nodes_per_call[name] * per_node / 1e3,
            )
        out[name] = a
    return out


def line(name: str, r: dict, measured_ms: float | None) -> str:
    """One roofline sentence."""
    text = (
        f"{name}: {r['flops_per_call'] / 1e6:.0f} MFLOP and {r['weight_bytes_per_call'] / 1e6:.1f} MB "
        f"of weight reads per control step ({r['steps']} steps × "
        f"{r['weight_bytes_per_step'] / 1e6:.2f} MB; working set "
        f"{r['unique_weight_bytes'] / 1e6:.1f} MB); one-thread sgemm {r['sgemm_peak_gflops']:.0f} "
        f"GFLOP/s peak ({r['sgemm_4row_gflops']:.0f} for numpy at 4 rows) → arithmetic floor "
        f"{r['arithmetic_floor_ms']:.2f} ms; weight "
        f"streaming {r['stream_gbps']:.1f} GB/s at that working set → memory floor "
        f"{r['memory_floor_ms']:.2f} ms"
    )
    if "dispatch_floor_ms" in r:
        text += (
            f"; the product graph has {r['product_nodes']} nodes at {r['ort_node_us']:.2f} µs "
            f"each for ONNX Runtime to dispatch → dispatch floor {r['dispatch_floor_ms']:.2f} ms"
        )
    if measured_ms is not None:
        bound = max(r["memory_floor_ms"], r["arithmetic_floor_ms"], r.get("dispatch_floor_ms", 0))
        text += (
            f"; measured product {measured_ms:.2f} ms = {measured_ms / r['memory_floor_ms']:.1f}× "
            f"the memory floor, {measured_ms / bound:.1f}× the tighter floor"
        )
    return text + "."


def batch_floors(r: dict, model_cfg, batch: int) -> dict:
    """Floors of one call for `batch` robots, from `measure`'s batch-1 figures: the FLOPs grow
    with the batch, the weight reads do not (each matrix is read once per step for all rows),
    nor does the node count. The arithmetic floor is given at the 1024³ peak and at numpy's
    rate for the model's own GEMM shape at this batch (4·batch rows, d -> ffn·d)."""
    d = model_cfg.d_model
    shaped = sgemm_gflops(model_cfg.horizon * batch, d, model_cfg.ffn_mult * d, repeats=5)
    flops = r["flops_per_call"] * batch
    out = {
        "batch": batch,
        "flops_per_call": flops,
        "sgemm_peak_gflops": r["sgemm_peak_gflops"],
        "sgemm_shaped_gflops": shaped,
        "arithmetic_floor_ms": flops / r["sgemm_peak_gflops"] / 1e6,
        "arithmetic_shaped_floor_ms": flops / shaped / 1e6,
        "memory_floor_ms": r["memory_floor_ms"],
    }
    if "dispatch_floor_ms" in r:
        out["dispatch_floor_ms"] = r["dispatch_floor_ms"]
    return out


def batch_line(name: str, f: dict) -> str:
    """One roofline sentence for a batch of robots (per call, and per robot)."""
    b = f["batch"]
    bound = max(f["arithmetic_floor_ms"], f["memory_floor_ms"], f.get("dispatch_floor_ms", 0))
    text = (
        f"{name} at batch {b}: {f['flops_per_call'] / 1e6:.0f} MFLOP per call → arithmetic floor "
        f"{f['arithmetic_floor_ms']:.2f} ms at the {f['sgemm_peak_gflops']:.0f} GFLOP/s peak "
        f"({f['arithmetic_floor_ms'] / b:.3f} ms per robot), "
        f"{f['arithmetic_shaped_floor_ms']:.2f} ms at numpy's {f['sgemm_shaped_gflops']:.0f} "
        f"GFLOP/s for the model's own GEMM shape ({f['arithmetic_shaped_floor_ms'] / b:.3f} ms "
        f"per robot); memory floor {f['memory_floor_ms']:.2f} ms"
    )
    if "dispatch_floor_ms" in f:
        text += f"; dispatch floor {f['dispatch_floor_ms']:.2f} ms"
    measured = f.get("product_median_ms")
    if measured is not None:
        text += (
            f"; measured product {measured:.2f} ms ({measured / b:.3f} ms per robot) = "
            f"{measured / bound:.1f}× the tightest floor"
        )
    return text + "."


def main(model_names: list[str], json_path: str | None) -> dict:
    from trainer.config import get_config

    cfgs = {name: get_config(name).model for name in model_names}
    result = measure(cfgs)
    for name in model_names:
        print(line(name, result[name], None))
    write_json(json_path, result)
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="walk,five-skill,small")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    main([m for m in args.models.split(",") if m], args.json)
