"""Shared helpers of the bench scripts: thread pinning, machine facts, statistics, tables, JSON.

Imported as `bench._common` whether a benchmark runs as `python -m bench.inference` or as
`python bench/inference.py` (bench is an installed package).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
CPU_FLAGS = ("avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16", "avx512_fp16", "amx_bf16")
CPU_FLAGS += ("amx_int8", "amx_tile")


def single_thread_env() -> None:
    """One BLAS/OpenMP thread for numpy and torch; call before importing either."""
    for name in THREAD_ENV:
        os.environ.setdefault(name, "1")


def _cpuinfo() -> tuple[str, list[str]]:
    model, flags = platform.processor() or "unknown", []
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return model, flags
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name":
            model = value.strip()
        elif key.strip() == "flags":
            present = set(value.split())
            flags = [f for f in CPU_FLAGS if f in present]
            break
    return model, flags


def _caches() -> dict[str, str]:
    out: dict[str, str] = {}
    base = Path("/sys/devices/system/cpu/cpu0/cache")
    for index in sorted(base.glob("index*")):
        try:
            level = (index / "level").read_text().strip()
            kind = (index / "type").read_text().strip()
            size = (index / "size").read_text().strip()
        except OSError:
            continue
        if kind != "Instruction":
            out[f"L{level}{'d' if kind == 'Data' else ''}"] = size
    return out


def busy_processes(limit: int = 4) -> list[str]:
    """The processes using the most CPU right now (besides this one): contention evidence."""
    try:
        text = subprocess.run(
            ["ps", "-eo", "pid,pcpu,args", "--sort=-pcpu", "--no-headers"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    rows = []
    for line in text.splitlines():
        pid, pcpu, args = (line.split(None, 2) + ["", ""])[:3]
        if int(pid) != os.getpid() and float(pcpu or 0) >= 5.0 and "ps -eo" not in args:
            rows.append(f"{pcpu}% {args[:90]}")
    return rows[:limit]


def machine_info() -> dict[str, Any]:
    """What the numbers were measured on (and whether anything else was running)."""
    model, flags = _cpuinfo()
    info: dict[str, Any] = {
        "cpu": model,
        "cpu_flags": flags,
        "cores": os.cpu_count(),
        "caches": _caches(),
        "python": platform.python_version(),
        "loadavg_start": [round(x, 2) for x in os.getloadavg()],
        "busy_processes_start": busy_processes(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "glibc_tunables": os.environ.get("GLIBC_TUNABLES", ""),
    }
    for module in ("numpy", "onnxruntime", "onnx", "torch", "zenoh", "mujoco", "openvino"):
        try:
            info[module] = __import__(module).__version__
        except (ImportError, AttributeError):
            continue
    try:  # the `iree` extra: iree.runtime has no __version__
        from iree.runtime.version import VERSION

        info["iree"] = VERSION
    except ImportError:
        pass
    return info


def finish_machine_info(info: dict[str, Any]) -> dict[str, Any]:
    info["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    info["busy_processes_end"] = busy_processes()
    return info


def summarize_ms(samples_s: list[float]) -> dict[str, float]:
    """Median / p99 / mean / min in milliseconds of a list of durations in seconds."""
    import numpy as np

    arr = np.asarray(samples_s) * 1e3
    return {
        "median_ms": float(np.median(arr)),
        "p99_ms": float(np.percentile(arr, 99)),
        "mean_ms": float(arr.mean()),
        "min_ms": float(arr.min()),
        "calls": int(arr.size),
    }


def markdown_table(rows: list[dict[str, Any]], columns: list[tuple[str, str, str]]) -> str:
    """columns: (key, header, format spec); None values print as an em dash."""
    lines = ["| " + " | ".join(h for _, h, _ in columns) + " |"]
    lines.append("|" + "|".join("---" for _ in columns) + "|")
    for row in rows:
        cells = []
        for key, _, spec in columns:
            value = row.get(key)
            cells.append("—" if value is None else format(value, spec))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_json(path: str | None, data: dict[str, Any]) -> None:
    if not path:
        return
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
