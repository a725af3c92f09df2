"""Try a candidate checkpoint in a child process with memory and time limits, before it can serve.

A checkpoint is code: a 2 KB graph can ask for gigabytes (ConstantOfShape driven by an input) or
take a second per call. `probe_checkpoint` first runs the static checks (`server.onnx_guard`), then
starts `python -m server.checkpoint_probe` with an address-space limit (RLIMIT_AS) and a CPU-time
limit set on itself before ONNX Runtime is imported, and a wall-clock timeout from the parent. The
child loads the model with the full engine validation (signature, smoke inference), times
`latency_runs` batch-1 inferences on two kinds of input, and prints one JSON line; the parent
then checks the budgets. Whatever the child does, the server process only reads its exit status
and that line, so a failing candidate leaves the active model serving.

The child always runs on CPU with one thread: an accelerator's runtime reserves far more address
space than any limit could allow, and the budget is about the graph, not the device.

    python -m server.checkpoint_probe checkpoints/go1_walk.onnx --max-memory-mb 1024
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from server.errors import CheckpointError
from server.onnx_guard import check_model_bytes


@dataclass(frozen=True)
class ProbeConfig:
    """Budgets a candidate must meet in its trial run."""

    max_memory_mb: int = 1024  # the child's address space (its whole process)
    max_latency_ms: float = 250.0  # slowest of the timed batch-1 inferences
    timeout_s: float = 60.0  # wall clock for the whole trial, start-up included
    latency_runs: int = 5

    def __post_init__(self) -> None:
        if self.max_memory_mb < 256:
            raise ValueError(f"`max_memory_mb` must be >= 256. Got {self.max_memory_mb}.")
        if self.max_latency_ms <= 0:
            raise ValueError(f"`max_latency_ms` must be > 0. Got {self.max_latency_ms}.")
        if self.timeout_s <= 0:
            raise ValueError(f"`timeout_s` must be > 0. Got {self.timeout_s}.")
        if self.latency_runs < 1:
            raise ValueError(f"`latency_runs` must be >= 1. Got {self.latency_runs}.")


@dataclass(frozen=True)
class ProbeResult:
    """What the trial measured."""

    peak_rss_mb: float
    max_latency_ms: float


def probe_checkpoint(data: bytes, config: ProbeConfig) -> ProbeResult:
    """Static checks, then the trial run on exactly these bytes (sent on the child's stdin, so
    what was tried is what will be loaded). Raises CheckpointError with the reason it failed."""
    check_model_bytes(data)
    command = [
        sys.executable,
        "-m",
        "server.checkpoint_probe",
        "-",
        "--max-memory-mb",
        str(config.max_memory_mb),
        "--cpu-seconds",
        str(max(1, int(config.timeout_s))),
        "--runs",
        str(config.latency_runs),
    ]
    # The child imports this very package (PYTHONPATH) and runs in an empty directory: nothing
    # in the server's working directory is on its path or reachable by a relative file name.
    package_root = str(Path(__file__).resolve().parents[1])
    path = os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH", "")) if p)
    # One thread everywhere: on a many-core host, BLAS thread pools and per-thread malloc arenas
    # would otherwise reserve address space that the limit counts.
    single = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    env = {**os.environ, **single, "MALLOC_ARENA_MAX": "2", "PYTHONPATH": path}
    try:
        with tempfile.TemporaryDirectory(prefix="probe-") as empty:
            done = subprocess.run(
                command,
                input=data,
                capture_output=True,
                timeout=config.timeout_s,
                env=env,
                cwd=empty,
                check=False,
            )
    except subprocess.TimeoutExpired as exc:
        raise CheckpointError(
            f"trial run did not finish within {config.timeout_s:.0f} s; refused"
        ) from exc
    lines = done.stdout.decode(errors="replace").strip().splitlines()
    report = _parse(lines[-1]) if lines else None
    if done.returncode != 0 or report is None:
        if report is not None and "error" in report:
            raise CheckpointError(str(report["error"])[:500])
        reason = f"exit status {done.returncode}" if done.returncode >= 0 else "killed"
        raise CheckpointError(
            f"trial run failed ({reason}) under a {config.max_memory_mb} MB memory limit; refused"
        )
    result = ProbeResult(float(report["peak_rss_mb"]), float(report["max_latency_ms"]))
    if result.max_latency_ms > config.max_latency_ms:
        raise CheckpointError(
            f"inference took {result.max_latency_ms:.0f} ms in the trial run; "
            f"the budget is {config.max_latency_ms:.0f} ms"
        )
    return result


def _parse(line: str) -> dict | None:
    try:
        report = json.loads(line)
    except ValueError:
        return None
    return report if isinstance(report, dict) else None


# Child side ----------------------------------------------------------------------------------


def _limit_self(max_memory_mb: int, cpu_seconds: int) -> None:
    memory = max_memory_mb * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu_seconds, cpu_seconds))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def _trial(data: bytes, runs: int) -> dict:
    import numpy as np

    from protocol import spaces
    from server.engine import EngineConfig, InferenceEngine

    engine = InferenceEngine.from_bytes(data, EngineConfig(warmup_runs=1), name="candidate")
    rng = np.random.default_rng(0)
    h = engine.history
    # The smoke inputs (a standing robot), then inputs off that pattern: a graph whose cost
    # depends on its input values should show it here, not on the first real request.
    zero = engine._smoke_inputs(1)
    wild = (
        rng.normal(0, 3, (1, h, spaces.STATE_DIM)).astype(np.float32),
        rng.normal(0, 3, (1, h, spaces.ACTION_DIM)).astype(np.float32),
        np.broadcast_to(engine.default_goal, (1, h, spaces.GOAL_DIM)).copy(),
        rng.standard_normal((1, *engine.noise_shape), dtype=np.float32),
    )
    slowest = 0.0
    for inputs in (zero, wild):
        for _ in range(runs):
            t0 = time.perf_counter()
            out = engine.infer(*inputs)
            slowest = max(slowest, (time.perf_counter() - t0) * 1e3)
            if not np.all(np.isfinite(out)):
                raise CheckpointError("trial inference returned NaN or Inf.")
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return {"peak_rss_mb": peak_kb / 1024, "max_latency_ms": slowest}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", help="the checkpoint, or - to read it from stdin")
    parser.add_argument("--max-memory-mb", type=int, default=ProbeConfig.max_memory_mb)
    parser.add_argument("--cpu-seconds", type=int, default=int(ProbeConfig.timeout_s))
    parser.add_argument("--runs", type=int, default=ProbeConfig.latency_runs)
    args = parser.parse_args(argv)
    data = sys.stdin.buffer.read() if args.path == "-" else Path(args.path).read_bytes()
    _limit_self(args.max_memory_mb, args.cpu_seconds)
    try:
        report = _trial(data, args.runs)
    except CheckpointError as exc:
        print(json.dumps({"error": exc.reason}), flush=True)
        return 1
    except MemoryError:
        print(json.dumps({"error": f"trial run exceeded {args.max_memory_mb} MB"}), flush=True)
        return 1
    print(json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
