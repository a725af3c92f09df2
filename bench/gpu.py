"""Inference on CUDA / TensorRT execution providers, where a GPU and a GPU onnxruntime exist.

    .venv/bin/python bench/gpu.py --json bench/results/gpu.json

Skips cleanly (exit 0, `{"skipped": reason}`) without `onnxruntime-gpu` or without a GPU; never
part of CI. Where it runs: the product (fused) and the traced graph of `walk`, `five-skill` and
`small`, at batch 1, 32 and 256, on each available GPU provider (TensorRT gets the traced graph:
it has no kernels for the com.microsoft fused ops), median / p99 over `--calls` calls.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from bench._common import machine_info, markdown_table, summarize_ms, write_json

GPU_PROVIDERS = ("TensorrtExecutionProvider", "CUDAExecutionProvider")


def skip_reason() -> str | None:
    try:
        import onnxruntime as ort
    except ImportError:
        return "onnxruntime is not installed"
    available = [p for p in GPU_PROVIDERS if p in ort.get_available_providers()]
    if not available:
        return "this onnxruntime build has no CUDA/TensorRT provider (needs onnxruntime-gpu)"
    if shutil.which("nvidia-smi") is None:
        return "no NVIDIA GPU (nvidia-smi not found)"
    return None


def run(models: list[str], batches: list[int], calls: int) -> list[dict]:
    import numpy as np
    import onnxruntime as ort

    from trainer.config import get_config
    from trainer.export import export_policy, random_policy

    rows = []
    with tempfile.TemporaryDirectory(prefix="dl-gpu-") as tmp:
        for name in models:
            cfg = get_config(name)
            policy = random_policy(cfg, seed=0)
            paths = {
                graph: export_policy(
                    policy, Path(tmp) / f"{name}-{graph}.onnx", config=cfg, graph=graph
                )
                for graph in ("fused", "traced")
            }
            mc, steps = policy.config, policy.sampling_steps()
            for provider in [p for p in GPU_PROVIDERS if p in ort.get_available_providers()]:
                for graph, path in paths.items():
                    if provider.startswith("Tensorrt") and graph == "fused":
                        continue
                    sess = ort.InferenceSession(
                        str(path), providers=[provider, "CPUExecutionProvider"]
                    )
                    if sess.get_providers()[0] != provider:
                        # ORT falls back to the CPU when a provider fails to load (missing CUDA
                        # or TensorRT libraries): such a row would time the CPU under a GPU name.
                        print(
                            f"skipped {name}/{graph} on {provider}: ORT ran {sess.get_providers()}"
                        )
                        continue
                    for batch in batches:
                        rng = np.random.default_rng(0)
                        feed = {
                            "state_history": rng.standard_normal(
                                (batch, mc.history, mc.state_dim), dtype=np.float32
                            ),
                            "action_history": rng.standard_normal(
                                (batch, mc.history, mc.action_dim), dtype=np.float32
                            ),
                            "goal_history": rng.standard_normal(
                                (batch, mc.history, mc.goal_dim), dtype=np.float32
                            ),
                            "noise": rng.standard_normal(
                                (batch, steps, mc.horizon, mc.action_dim), dtype=np.float32
                            ),
                        }
                        for _ in range(20):
                            sess.run(None, feed)
                        samples = []
                        for _ in range(calls):
                            t0 = time.perf_counter()
                            sess.run(None, feed)
                            samples.append(time.perf_counter() - t0)
                        stats = summarize_ms(samples)
                        rows.append(
                            {
                                "model": name,
                                "provider": provider.removesuffix("ExecutionProvider"),
                                "graph": graph,
                                "batch": batch,
                                **stats,
                                "per_robot_ms": stats["median_ms"] / batch,
                            }
                        )
    return rows


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="walk,five-skill,small")
    parser.add_argument("--batches", default="1,32,256")
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    reason = skip_reason()
    if reason:
        print(f"bench/gpu.py skipped: {reason}")
        out = {"skipped": reason}
        write_json(args.json, out)
        return out
    rows = run(
        [m for m in args.models.split(",") if m],
        [int(b) for b in args.batches.split(",") if b],
        args.calls,
    )
    columns = [
        ("model", "model", "s"),
        ("provider", "provider", "s"),
        ("graph", "graph", "s"),
        ("batch", "batch", "d"),
        ("median_ms", "median ms", ".3f"),
        ("p99_ms", "p99 ms", ".3f"),
        ("per_robot_ms", "ms / robot", ".4f"),
    ]
    print(markdown_table(rows, columns))
    out = {"results": rows, "machine": machine_info()}
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
