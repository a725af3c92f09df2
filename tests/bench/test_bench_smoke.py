"""Smoke tests of the bench scripts: they run with tiny settings and write the documented JSON.

Correctness only (layout, finite numbers, exact variants exact); no timing assertions.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RESULT_KEYS = {"model", "variant", "median_ms", "p99_ms", "speedup_vs_eager", "max_abs_diff"}


def _run(script: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "bench" / script), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_inference_json_layout(tmp_path: Path) -> None:
    out = tmp_path / "inference.json"
    variants = "pytorch-eager,onnx-traced,fused[contrib/contrib/add],product,product-int8w"
    variants += ",product-int8dyn[qattention]"
    proc = _run(
        "inference.py",
        *("--models", "tiny", "--calls", "20", "--warmup", "2", "--rounds", "1"),
        *("--variants", variants, "--json", str(out)),
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = json.loads(out.read_text())
    assert {"results", "machine", "roofline"} <= set(data)
    rows = {r["variant"]: r for r in data["results"]}
    assert set(rows) == set(variants.split(","))
    for row in rows.values():
        assert set(row) >= RESULT_KEYS and row["model"] == "tiny"
        assert all(
            math.isfinite(row[k]) and row[k] >= 0 for k in RESULT_KEYS - {"model", "variant"}
        )
        assert row["p99_ms"] >= row["median_ms"] > 0
    assert rows["pytorch-eager"]["speedup_vs_eager"] == 1.0
    for exact in ("onnx-traced", "fused[contrib/contrib/add]", "product"):
        assert rows[exact]["max_abs_diff"] < 1e-4 and not rows[exact]["lossy"]
    assert rows["product-int8w"]["lossy"] and rows["product-int8dyn[qattention]"]["lossy"]
    assert 0 < rows["product-int8dyn[qattention]"]["max_abs_diff"] < 0.1
    assert data["machine"]["cores"] >= 1 and "cpu" in data["machine"]
    assert data["roofline"]["tiny"]["flops_per_call"] > 0
    assert data["roofline"]["tiny"]["product_nodes"] > 100  # 10 unrolled steps
    # Both are timings: their order is the bench's finding, not a test (it flips under load).
    assert data["roofline"]["tiny"]["dispatch_floor_ms"] > 0
    assert data["roofline"]["tiny"]["product_median_ms"] > 0
    assert "| product |" in proc.stdout


def test_gpu_skips_cleanly_without_a_gpu(tmp_path: Path) -> None:
    import onnxruntime as ort

    if "CUDAExecutionProvider" in ort.get_available_providers():
        pytest.skip("a CUDA build of onnxruntime is installed; the skip path is not taken")
    out = tmp_path / "gpu.json"
    proc = _run("gpu.py", "--json", str(out), timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "skipped" in json.loads(out.read_text())


def test_roofline_arithmetic_counts() -> None:
    from bench.roofline import arithmetic
    from trainer.config import get_config

    walk = arithmetic(get_config("walk").model)
    d, layers = 128, 6
    per_layer = 6 * d * d + 2 * d * 4 * d  # qkv (3d²) + 3 projections + FFN
    assert walk["weight_bytes_per_step"] == 4 * (layers * per_layer + 2 * 12 * d)
    assert (
        walk["steps"] == 10 and walk["flops_per_call"] > 2 * 4 * walk["weight_bytes_per_step"] / 4
    )
    assert arithmetic(get_config("walk/tf-rhc").model)["steps"] == 1


def _fleet(tmp_path: Path, fleet: str, *extra: str) -> tuple[dict, str]:
    """bench/fleet.py briefly (batching on): its JSON and stdout."""
    out = tmp_path / "fleet.json"
    proc = _run(
        "fleet.py",
        *("--fleet", fleet, "--duration", "1", "--warmup", "0.5", "--configs", "batch32"),
        *extra,
        *("--json", str(out)),
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(out.read_text()), proc.stdout


def test_fleet_json_layout(tmp_path: Path) -> None:
    """A real server process and two fleet sizes, briefly: every request accounted for."""
    from trainer.export import export_random_checkpoint

    ckpt = export_random_checkpoint(tmp_path / "tiny.onnx", "tiny")
    data, stdout = _fleet(tmp_path, "1,2", "--checkpoint", str(ckpt))
    assert [r["robots"] for r in data["results"]] == [1, 2]
    for row in data["results"]:
        assert row["config"] == "batch32" and row["requests"] >= 25 * row["robots"]
        assert row["replies"] <= row["requests"] and 0.0 <= row["miss_rate"] <= 1.0
    assert set(data["headline"]) == {"batch32"} and data["server_args"] == []
    assert "Headline:" in stdout


def test_sse_flood_json_layout(tmp_path: Path) -> None:
    """The event-stream flood, briefly: past the cap (32) streams are refused, requests flow."""
    out = tmp_path / "sse.json"
    proc = _run(
        "sse_flood.py",
        *("--streams", "0,40", "--duration", "1", "--json", str(out)),
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads(out.read_text())
    assert [(r["streams_opened"], r["streams_accepted"]) for r in rows] == [(0, 0), (40, 32)]
    assert all(r["requests"] > 0 and math.isfinite(r["p95_ms"]) for r in rows)
    assert all(0 <= r["failed"] <= r["requests"] for r in rows)  # counted, not dropped


def _inference(tmp_path: Path, *args: str, timeout: float = 120) -> tuple[dict, str]:
    """bench/inference.py with few calls: its JSON and stdout."""
    out = tmp_path / "inference.json"
    proc = _run(
        "inference.py",
        *("--calls", "6", "--warmup", "1", "--rounds", "1"),
        *args,
        "--json",
        str(out),
        timeout=timeout,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(out.read_text()), proc.stdout


def test_inference_shipped_without_training_run(tmp_path: Path) -> None:
    """A fresh clone has checkpoints/ but no runs/: `shipped` still runs, on the file's architecture."""
    data, _ = _inference(
        tmp_path,
        *("--models", "shipped", "--shipped-run", str(tmp_path / "no-run"), "--no-roofline"),
        *("--variants", "pytorch-eager,product,checkpoint-file"),
    )
    rows = {r["variant"]: r for r in data["results"]}
    assert set(rows) == {"pytorch-eager", "product", "checkpoint-file"}
    assert rows["product"]["max_abs_diff"] < 1e-4
    assert rows["checkpoint-file"]["max_abs_diff"] is None  # other weights: no parity claim
    assert rows["checkpoint-file"]["median_ms"] > 0
    shipped = data["models"]["shipped"]
    assert "random init" in shipped["label"]
    assert (shipped["d_model"], shipped["n_layers"], shipped["steps"]) == (64, 4, 10)


def test_inference_batches(tmp_path: Path) -> None:
    """`--batches 1,3`: every variant at each batch size, per-robot cost and a batch roofline."""
    data, stdout = _inference(
        tmp_path, *("--models", "tiny", "--batches", "1,3", "--variants", "pytorch-eager,product")
    )
    rows = {(r["variant"], r["batch"]): r for r in data["results"]}
    assert set(rows) == {(v, b) for v in ("pytorch-eager", "product") for b in (1, 3)}
    for (_, batch), row in rows.items():
        assert row["per_robot_ms"] == pytest.approx(row["median_ms"] / batch)
    assert rows[("product", 3)]["max_abs_diff"] < 1e-4  # exact at batch 3 too
    floors = data["roofline"]["tiny"]["batches"]["3"]
    assert floors["flops_per_call"] == pytest.approx(3 * data["roofline"]["tiny"]["flops_per_call"])
    assert floors["product_median_ms"] == rows[("product", 3)]["median_ms"]
    assert "batch 3, one thread" in stdout


def test_fleet_serves_the_shipped_checkpoint_by_default(tmp_path: Path) -> None:
    """Without `--checkpoint` (a fresh clone, no training run): the shipped file is served."""
    data, _ = _fleet(tmp_path, "1")
    assert Path(data["checkpoint"]) == Path("checkpoints/go1_walk.onnx")
    assert data["results"][0]["replies"] > 0


def test_inference_iree_row(tmp_path: Path) -> None:
    """`product-iree` (the `iree` extra is in `dev`, so CI has it): the product file on the
    engine's IREE backend, each batch size compiled, as exact as ORT's product."""
    data, stdout = _inference(
        tmp_path,
        *("--models", "tiny", "--batches", "1,3", "--no-roofline"),
        *("--variants", "pytorch-eager,product,product-iree"),
        timeout=300,
    )
    rows = {(r["variant"], r["batch"]): r for r in data["results"]}
    assert {("product-iree", 1), ("product-iree", 3)} <= set(rows)
    for batch in (1, 3):
        row = rows[("product-iree", batch)]
        assert row["max_abs_diff"] < 1e-4 and not row["lossy"] and row["median_ms"] > 0
        assert "IREE llvm-cpu local-sync (batch 1,3)" in row["note"]
    assert "| product-iree |" in stdout
