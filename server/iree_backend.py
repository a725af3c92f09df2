"""An optional second engine backend: the checkpoint compiled ahead of time by IREE for this CPU.

`InferenceEngine` with `EngineConfig(backend="iree")` still loads the checkpoint into ONNX Runtime
to read and validate it; inference then runs through this module instead. The checkpoint's graph
is rewritten into standard ONNX (`server.onnx_standard`), imported with `iree-import-onnx`,
compiled for `llvm-cpu` with the host's instruction set and run on the `local-sync` driver (the
calling thread only, like ORT with one intra-op thread).

Batch sizes are compiled, not dynamic: a dynamic batch dimension measured 2-3x slower than a
pinned one (`bench/iree_probe.py --dynamic-batch`). The engine compiles each size in
`batch_sizes` (1 always among them) and runs a batch of B as pieces of the largest compiled size
that fits, so no request is padded. Each compiled module is cached on disk under the
checkpoint's sha256, the batch size and a digest of the compiler's version, its flags, the host
CPU and the rewrite's version: the first load of a checkpoint pays the compile (15-25 s per size
for the shipped DDPM on one core), later loads read the file.

Needs `pip install -e .[iree]` (iree-base-compiler, iree-base-runtime, onnx); torch-free.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from protocol import spaces

# One module call at a time: IREE does not document a context as safe for concurrent calls, so
# several inference workers share one compiled module in turn (ORT's sessions run in parallel).
TARGET_FLAGS = (
    "--iree-hal-target-device=local",
    "--iree-hal-local-target-device-backends=llvm-cpu",
    "--iree-llvmcpu-target-cpu=host",
)
# Chosen by bench/iree_probe.py (docs/results.md, "Another compiler: IREE"): on the shipped DDPM O2 beat
# O3 with data tiling and ukernels at batch 1 (0.46 against 0.63 ms) and at batch 32 (12.5
# against 22.2 ms); data tiling won only for `walk` at batch 1 (weights larger than L2).
COMPILE_FLAGS = (*TARGET_FLAGS, "--iree-opt-level=O2")
DRIVER = "local-sync"


def available() -> bool:
    """Whether the `iree` extra is installed."""
    try:
        import iree.compiler  # noqa: F401
        import iree.runtime  # noqa: F401
        import onnx  # noqa: F401
    except ImportError:
        return False
    return True


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "diffuseloco" / "iree"


def _host_cpu() -> str:
    """The CPU's model and feature flags: `target-cpu=host` code may not run on another CPU, and a
    cache directory can be shared between machines."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return "unknown"
    wanted = ("model name", "flags")
    found = {
        k.strip(): v.strip()
        for k, _, v in (ln.partition(":") for ln in lines)
        if k.strip() in wanted
    }
    return " ".join(found.get(k, "") for k in wanted)


def _toolchain_digest() -> str:
    """Changes with the compiler's version, its flags, the host CPU or the rewrite, so a stale
    module is never reused."""
    from iree.compiler.version import VERSION

    from server.onnx_standard import FORM_VERSION

    text = " ".join((VERSION, *COMPILE_FLAGS, f"form{FORM_VERSION}", _host_cpu()))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def standard_model_at_batch(data: bytes, batch: int | None):
    """The checkpoint as default-domain ONNX with its batch dimension pinned to `batch` (None:
    left dynamic, only for bench/iree_probe.py's comparison)."""
    import onnx

    from server.onnx_standard import to_standard

    model = to_standard(onnx.load_from_string(data))
    graph = model.graph
    for value in [*graph.input, *graph.output] if batch is not None else []:
        value.type.tensor_type.shape.dim[0].dim_value = batch
    return model


def compile_module(data: bytes, batch: int | None, flags: tuple[str, ...] = COMPILE_FLAGS) -> bytes:
    """The IREE module (vmfb) of the checkpoint `data` at batch size `batch` (no cache)."""
    import onnx
    from iree.compiler.tools import binaries

    with tempfile.TemporaryDirectory(prefix="diffuseloco-iree-") as tmp:
        onnx_path, mlir, vmfb = (Path(tmp) / f"model.{ext}" for ext in ("onnx", "mlir", "vmfb"))
        onnx.save(standard_model_at_batch(data, batch), str(onnx_path))
        importer = [sys.executable, "-m", "iree.compiler.tools.import_onnx"]
        _run([*importer, str(onnx_path), "-o", str(mlir)])
        _run([binaries.find_tool("iree-compile"), str(mlir), *flags, "-o", str(vmfb)])
        return vmfb.read_bytes()


def _run(cmd: list[str]) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        tool = Path(cmd[0]).name if cmd[0] != sys.executable else cmd[2]
        raise RuntimeError(f"{tool} failed: {done.stderr.strip()[-400:]}")


def cached_module(data: bytes, batch: int, cache_dir: Path) -> bytes:
    """`compile_module`, read from `cache_dir` when this checkpoint was compiled before."""
    key = f"{hashlib.sha256(data).hexdigest()}-b{batch}-{_toolchain_digest()}.vmfb"
    path = cache_dir / key
    if path.is_file():
        return path.read_bytes()
    module = compile_module(data, batch)
    cache_dir.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(f".{os.getpid()}.partial")
    partial.write_bytes(module)
    partial.replace(path)  # atomic: a concurrent load reads a whole file or none
    return module


def entry_point(module_bytes: bytes) -> Callable[..., object]:
    """The module's one public function, on a context of its own on the `local-sync` driver."""
    import iree.runtime as ireert

    ctx = ireert.SystemContext(config=ireert.Config(DRIVER))
    ctx.add_vm_module(ireert.VmModule.copy_buffer(ctx.instance, module_bytes))
    module = next(m for name, m in ctx.modules.items() if name != "hal")
    # The importer names the function after the ONNX graph; `$async` and `__init` are IREE's own.
    names = [n for n in module.vm_module.function_names if "$" not in n and not n.startswith("__")]
    if len(names) != 1:
        raise RuntimeError(f"expected one entry function in the IREE module. Got {names}.")
    return module[names[0]]


@dataclass
class IreeBackend:
    """Compiled entry points by batch size; `run` has ORT's `session.run` contract for actions."""

    entries: dict[int, Callable[..., object]]
    lock: threading.Lock

    @classmethod
    def compile(cls, data: bytes, batch_sizes: tuple[int, ...], cache_dir: Path) -> IreeBackend:
        entries = {
            b: entry_point(cached_module(data, b, cache_dir)) for b in sorted(set(batch_sizes))
        }
        return cls(entries, threading.Lock())

    @property
    def label(self) -> str:
        return f"IREE llvm-cpu {DRIVER} (batch {','.join(map(str, self.entries))})"

    def run(self, feeds: dict[str, np.ndarray]) -> np.ndarray:
        """actions (B, n, 12) for feeds of any batch B, in pieces of compiled sizes."""
        total = feeds[spaces.ONNX_INPUTS[0]].shape[0]
        pieces, start = [], 0
        with self.lock:  # one IREE context per size, not documented as re-entrant
            while start < total:
                size = max(b for b in self.entries if b <= total - start)
                args = [feeds[name][start : start + size] for name in spaces.ONNX_INPUTS]
                pieces.append(np.asarray(self.entries[size](*args)))
                start += size
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces, axis=0)
