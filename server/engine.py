"""The inference engine: one ONNX Runtime session over one validated checkpoint.

`EngineConfig(backend="iree")` runs inference through the checkpoint compiled by IREE instead
(`server.iree_backend`, optional: `pip install -e .[iree]`); ONNX Runtime still loads and
validates the file, and stays the default.

Usable on its own (no Zenoh, no HTTP), e.g. as an in-process policy for evaluation:

    from server.engine import EngineConfig, InferenceEngine, NoiseSource

    engine = InferenceEngine.from_path("checkpoints/walk.onnx", EngineConfig(intra_op_threads=1))
    noise = NoiseSource(seed=0)
    plan = engine.infer_one(states, actions, goals, noise.draw("go1", seq, engine.noise_shape))  # (n, 12)

Loading validates everything the server relies on (docs/architecture.md §6): the JSON metadata against the
protocol's spaces, the graph's input/output names, ranks, fixed dims and dtypes against the
metadata, and a smoke inference (finite output of the right shape). Any failure raises
`CheckpointError`; an engine that exists is one that works.
"""

from __future__ import annotations

import hashlib
import logging
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import onnxruntime as ort

from protocol import spaces
from protocol.checkpoint_metadata import CheckpointMetadata
from server.errors import CheckpointError
from server.metadata import parse_metadata

if TYPE_CHECKING:
    from server.iree_backend import IreeBackend

logger = logging.getLogger(__name__)

CHECKPOINT_ID_HEX = 16  # sha256 prefix that names a checkpoint in every reply
PROVIDERS: dict[str, str] = {
    "cpu": "CPUExecutionProvider",
    "cuda": "CUDAExecutionProvider",
    "tensorrt": "TensorrtExecutionProvider",
    "openvino": "OpenVINOExecutionProvider",
}
BACKENDS = ("onnxruntime", "iree")
GRAPH_OPT_LEVELS: dict[str, ort.GraphOptimizationLevel] = {
    "disable": ort.GraphOptimizationLevel.ORT_DISABLE_ALL,
    "basic": ort.GraphOptimizationLevel.ORT_ENABLE_BASIC,
    "extended": ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED,
    "all": ort.GraphOptimizationLevel.ORT_ENABLE_ALL,
}


@dataclass(frozen=True)
class EngineConfig:
    """How to build the ORT session. Defaults suit a 2-core laptop without a GPU."""

    providers: tuple[str, ...] = ("cpu",)  # preference order; CPU is always the last resort
    intra_op_threads: int = 1
    inter_op_threads: int = 1
    graph_optimization: str = "all"
    warmup_runs: int = 3
    backend: str = "onnxruntime"  # or "iree" (server.iree_backend)
    iree_batch_sizes: tuple[int, ...] = (1,)  # sizes compiled for "iree"; 1 must be among them
    # Where "iree" keeps compiled modules, by checkpoint sha256; "" = ~/.cache/diffuseloco/iree.
    iree_cache_dir: str = ""

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"`backend` must be one of {BACKENDS}. Got {self.backend!r}.")
        if 1 not in self.iree_batch_sizes or min(self.iree_batch_sizes) < 1:
            raise ValueError(
                f"`iree_batch_sizes` must be sizes >= 1 including 1. Got {self.iree_batch_sizes}."
            )
        unknown = [p for p in self.providers if p not in PROVIDERS]
        if unknown or not self.providers:
            raise ValueError(
                f"`providers` must be a non-empty subset of {list(PROVIDERS)}. Got {self.providers}."
            )
        if self.intra_op_threads < 0 or self.inter_op_threads < 0:
            raise ValueError(
                f"`intra_op_threads`/`inter_op_threads` must be >= 0 (0 = ORT default). "
                f"Got {self.intra_op_threads}/{self.inter_op_threads}."
            )
        if self.graph_optimization not in GRAPH_OPT_LEVELS:
            raise ValueError(
                f"`graph_optimization` must be one of {list(GRAPH_OPT_LEVELS)}. Got {self.graph_optimization!r}."
            )
        if self.warmup_runs < 0:
            raise ValueError(f"`warmup_runs` must be >= 0. Got {self.warmup_runs}.")


def resolve_providers(wanted: tuple[str, ...]) -> list[str]:
    """ORT provider names for `wanted`, dropping those this onnxruntime build lacks; CPU always last."""
    available = set(ort.get_available_providers())
    chosen: list[str] = []
    for name in wanted:
        provider = PROVIDERS[name]
        if provider == PROVIDERS["cpu"]:
            continue
        if provider in available:
            chosen.append(provider)
        else:
            logger.warning("execution provider %s is not available here; skipping it", provider)
    chosen.append(PROVIDERS["cpu"])
    return chosen


def checkpoint_id_of(data: bytes) -> str:
    """The content id of a checkpoint: a sha256 prefix of its bytes."""
    return hashlib.sha256(data).hexdigest()[:CHECKPOINT_ID_HEX]


class NoiseSource:
    """Standard-normal sampling noise, a pure function of (seed, robot id, request seq).

    Stateless on purpose: any replica answers a given request with the same actions, a lockstep
    evaluation is reproducible against a long-running server, and nothing grows per robot.
    """

    def __init__(self, seed: int = 0) -> None:
        # numpy seeds only with non-negative integers; refusing here keeps a bad seed from
        # turning every later request into an INTERNAL error.
        if seed < 0:
            raise ValueError(f"`seed` must be >= 0. Got {seed}.")
        self.seed = seed

    def draw(self, robot_id: str, seq: int, shape: tuple[int, ...]) -> np.ndarray:
        gen = np.random.default_rng([self.seed, zlib.crc32(robot_id.encode()), seq])
        return gen.standard_normal(shape, dtype=np.float32)


def _session_options(config: EngineConfig) -> ort.SessionOptions:
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = config.intra_op_threads
    opts.inter_op_num_threads = config.inter_op_threads
    opts.graph_optimization_level = GRAPH_OPT_LEVELS[config.graph_optimization]
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.log_severity_level = 3  # errors only; ORT warnings about unused initializers are noise
    return opts


def _open_session(data: bytes, config: EngineConfig) -> ort.InferenceSession:
    """An ORT session on the preferred providers; if an accelerator fails to initialize, CPU alone."""
    providers = resolve_providers(config.providers)
    attempts = [providers] if providers == [PROVIDERS["cpu"]] else [providers, [PROVIDERS["cpu"]]]
    error: Exception | None = None
    for attempt in attempts:
        try:
            return ort.InferenceSession(
                data, sess_options=_session_options(config), providers=attempt
            )
        except Exception as exc:  # ORT raises several pybind types (InvalidProtobuf, Fail, ...)
            error = exc
            if attempt is not attempts[-1]:
                logger.warning(
                    "session on %s failed (%s); retrying on CPU only", attempt, str(exc)[:200]
                )
    raise CheckpointError(f"onnxruntime cannot load the model: {error}".strip()[:500]) from error


class InferenceEngine:
    """A validated checkpoint behind an ORT session. Thread-safe: ORT's `run` is re-entrant."""

    def __init__(
        self,
        session: ort.InferenceSession,
        metadata: CheckpointMetadata,
        checkpoint_id: str,
        name: str = "",
    ) -> None:
        self.session = session
        self.checkpoint_metadata = metadata
        self.metadata: dict[str, Any] = metadata.to_dict()  # the document, as status shows it
        self.checkpoint_id = checkpoint_id
        self.name = name
        self.history: int = metadata.history  # h
        self.horizon: int = metadata.horizon  # n
        self.sampling_steps: int = metadata.sampling_steps  # S
        self.goal_ranges = dict(metadata.goal_ranges)
        self.default_goal = np.array(
            [metadata.default_goal[k] for k in spaces.GOAL_FIELDS], dtype=np.float32
        )
        self.fixed_batch: int | None = None  # set by _check_signature when the graph pins B
        self.providers: list[str] = list(session.get_providers())
        self.iree: IreeBackend | None = None  # set by from_bytes for EngineConfig(backend="iree")

    # Construction ---------------------------------------------------------------------------

    @classmethod
    def from_path(cls, path: str | Path, config: EngineConfig | None = None) -> InferenceEngine:
        """Load, validate, smoke-test and warm up the checkpoint at `path`."""
        path = Path(path)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise CheckpointError(f"cannot read {path.name}: {exc.strerror or exc}") from exc
        return cls.from_bytes(data, config, name=path.name)

    @classmethod
    def from_bytes(
        cls, data: bytes, config: EngineConfig | None = None, name: str = ""
    ) -> InferenceEngine:
        """Like `from_path`, from the checkpoint's bytes (the id is their hash)."""
        config = config or EngineConfig()
        started = time.perf_counter()
        session = _open_session(data, config)
        metadata = parse_metadata(dict(session.get_modelmeta().custom_metadata_map))
        engine = cls(session, metadata, checkpoint_id_of(data), name=name)
        engine._check_signature()
        if config.backend == "iree":
            engine._use_iree(data, config)
        engine._smoke_test()
        engine.warm_up(config.warmup_runs)
        logger.info(
            "loaded checkpoint %s (%s): h=%d n=%d S=%d sampler=%s providers=%s in %.0f ms",
            name or "<bytes>",
            engine.checkpoint_id,
            engine.history,
            engine.horizon,
            engine.sampling_steps,
            metadata.sampler,
            engine.providers,
            (time.perf_counter() - started) * 1e3,
        )
        return engine

    def _use_iree(self, data: bytes, config: EngineConfig) -> None:
        from server import iree_backend

        if not iree_backend.available():
            raise CheckpointError("backend `iree` needs the iree extra: pip install -e .[iree]")
        if self.fixed_batch is not None:
            raise CheckpointError("backend `iree` needs a graph with a dynamic batch dimension")
        cache = Path(config.iree_cache_dir) if config.iree_cache_dir else None
        try:
            self.iree = iree_backend.IreeBackend.compile(
                data, config.iree_batch_sizes, cache or iree_backend.default_cache_dir()
            )
        except Exception as exc:  # an unsupported op, an import or compile failure
            raise CheckpointError(f"IREE cannot compile the model: {exc}".strip()[:500]) from exc
        self.providers = [self.iree.label]

    def _expected_shapes(self) -> dict[str, tuple[int | None, ...]]:
        h, n, s = self.history, self.horizon, self.sampling_steps
        return {
            "state_history": (None, h, spaces.STATE_DIM),
            "action_history": (None, h, spaces.ACTION_DIM),
            "goal_history": (None, h, spaces.GOAL_DIM),
            "noise": (None, s, n, spaces.ACTION_DIM),
            "actions": (None, n, spaces.ACTION_DIM),
        }

    def _check_signature(self) -> None:
        inputs = {i.name: i for i in self.session.get_inputs()}
        outputs = {o.name: o for o in self.session.get_outputs()}
        if set(inputs) != set(spaces.ONNX_INPUTS):
            raise CheckpointError(
                f"graph inputs must be {list(spaces.ONNX_INPUTS)}. Got {sorted(inputs)}."
            )
        if not set(spaces.ONNX_OUTPUTS) <= set(outputs):
            raise CheckpointError(
                f"graph outputs must include {list(spaces.ONNX_OUTPUTS)}. Got {sorted(outputs)}."
            )
        batch_dims: set[int] = set()
        for name, want in self._expected_shapes().items():
            arg = inputs.get(name) or outputs[name]
            if arg.type != "tensor(float)":
                raise CheckpointError(f"graph `{name}` must be tensor(float). Got {arg.type}.")
            shape = list(arg.shape)
            if len(shape) != len(want):
                raise CheckpointError(
                    f"graph `{name}` must have rank {len(want)}. Got shape {shape}."
                )
            for axis, (got, exp) in enumerate(zip(shape, want, strict=True)):
                if axis == 0:
                    if isinstance(got, int):
                        batch_dims.add(got)
                elif isinstance(got, int) and got != exp:
                    raise CheckpointError(
                        f"graph `{name}` axis {axis} is {got}; the metadata says {exp} (shape {shape})."
                    )
        if len(batch_dims) > 1:
            raise CheckpointError(f"graph pins inconsistent batch sizes {sorted(batch_dims)}.")
        if batch_dims:
            self.fixed_batch = batch_dims.pop()
            if self.fixed_batch < 1:
                raise CheckpointError(f"graph pins batch size {self.fixed_batch}.")

    def _smoke_inputs(self, batch: int) -> tuple[np.ndarray, ...]:
        rng = np.random.default_rng(0)
        h = self.history
        states = np.zeros((batch, h, spaces.STATE_DIM), np.float32)
        states[:, :, 2 * spaces.NUM_JOINTS + 2] = -1.0  # projected gravity of a level base
        actions = np.zeros((batch, h, spaces.ACTION_DIM), np.float32)
        goals = np.broadcast_to(self.default_goal, (batch, h, spaces.GOAL_DIM)).copy()
        noise = rng.standard_normal((batch, *self.noise_shape), dtype=np.float32)
        return states, actions, goals, noise

    def _smoke_test(self) -> None:
        batch = self.fixed_batch or 2
        try:
            # Batch 1 first: ORT keeps the fastest execution plan for the first input shape it
            # runs (measured: batch-1 calls 25 % slower for good after a first call at batch 2).
            if batch != 1:
                self.infer(*self._smoke_inputs(1))
            out = self.infer(*self._smoke_inputs(batch))
        except CheckpointError:
            raise
        except Exception as exc:  # any ORT runtime failure means the checkpoint is unusable
            raise CheckpointError(f"smoke inference failed: {exc}".strip()[:500]) from exc
        want = (batch, self.horizon, spaces.ACTION_DIM)
        if out.shape != want:
            raise CheckpointError(f"smoke inference returned shape {out.shape}; expected {want}.")
        if not np.all(np.isfinite(out)):
            raise CheckpointError("smoke inference returned NaN or Inf.")

    def warm_up(self, runs: int) -> None:
        """Run `runs` batch-1 inferences so the first real request pays no lazy-init cost."""
        inputs = self._smoke_inputs(1)
        for _ in range(runs):
            self.infer(*inputs)

    # Inference ------------------------------------------------------------------------------

    @property
    def noise_shape(self) -> tuple[int, int, int]:
        """The per-request noise shape (S, n, ACTION_DIM)."""
        return (self.sampling_steps, self.horizon, spaces.ACTION_DIM)

    def infer(
        self, states: np.ndarray, actions: np.ndarray, goals: np.ndarray, noise: np.ndarray
    ) -> np.ndarray:
        """a[t:t+n] for a batch: states (B,h,30), actions (B,h,12), goals (B,h,3), noise (B,S,n,12)
        -> actions (B,n,12) float32. Raises ValueError on shapes that do not fit this checkpoint."""
        feeds = {
            "state_history": np.ascontiguousarray(states, dtype=np.float32),
            "action_history": np.ascontiguousarray(actions, dtype=np.float32),
            "goal_history": np.ascontiguousarray(goals, dtype=np.float32),
            "noise": np.ascontiguousarray(noise, dtype=np.float32),
        }
        batch = feeds["state_history"].shape[0] if feeds["state_history"].ndim else 0
        for name, want in self._expected_shapes().items():
            if name in feeds and feeds[name].shape != (batch, *want[1:]):
                raise ValueError(
                    f"`{name}` must have shape {(batch, *want[1:])}. Got {feeds[name].shape}."
                )
        if batch < 1:
            raise ValueError("batch must hold at least one request")
        if self.fixed_batch is not None and batch != self.fixed_batch:
            if self.fixed_batch != 1:
                raise ValueError(
                    f"this checkpoint only runs batch size {self.fixed_batch}. Got {batch}."
                )
            rows = [
                self.session.run(["actions"], {k: v[i : i + 1] for k, v in feeds.items()})[0]
                for i in range(batch)
            ]
            return np.concatenate(rows, axis=0)
        if self.iree is not None:
            return self.iree.run(feeds)
        return self.session.run(["actions"], feeds)[0]

    def infer_one(
        self, states: np.ndarray, actions: np.ndarray, goals: np.ndarray, noise: np.ndarray
    ) -> np.ndarray:
        """One request: states (h,30), actions (h,12), goals (h,3), noise (S,n,12) -> (n,12)."""
        return self.infer(states[None], actions[None], goals[None], noise[None])[0]
