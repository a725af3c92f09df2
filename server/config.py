"""Typed server settings, declared once on the one configuration mechanism (protocol.settings).

Precedence: flags (or keyword arguments) > environment (`DIFFUSELOCO_HTTP_PORT=8001`,
`DIFFUSELOCO_API_TOKEN=...`) > a `--config-file` > defaults. Defaults run on a laptop with no
GPU. Building settings validates them; errors name the field and the value.
"""

from __future__ import annotations

import logging
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import NoDecode

from protocol.keys import validate_id
from protocol.session import ZenohSettings
from protocol.settings import ENV_ONLY

# The CLI builds `serve`'s flags from this class for every `diffuseloco` command, so the
# component modules (onnxruntime, zenoh) are imported only where a component config is built.
if TYPE_CHECKING:
    from server.checkpoint_probe import ProbeConfig
    from server.engine import EngineConfig
    from server.inference_service import ServiceConfig

logger = logging.getLogger(__name__)


def _default_server_id() -> str:
    return f"server-{uuid.uuid4().hex[:8]}"


class ServerSettings(ZenohSettings):
    """Everything `diffuseloco serve` can be told (flags, DIFFUSELOCO_* variables, a config file)."""

    # Checkpoints
    checkpoint: str | None = Field(
        None,
        description="checkpoint name in --checkpoint-dir, or a path to import "
        "(used when no ACTIVE record)",
    )
    checkpoint_dir: Path = Field(Path("checkpoints"), description="checkpoint directory")
    max_upload_mb: float = Field(256.0, gt=0, description="checkpoint upload limit, MB")
    # A candidate's trial run (server.checkpoint_probe) before it may become active
    candidate_max_memory_mb: int = Field(
        1024, ge=256, description="address-space limit of a new checkpoint's trial run, MB"
    )
    candidate_max_latency_ms: float = Field(
        250.0,
        gt=0,
        description="slowest batch-1 inference a new checkpoint may take in its trial run",
    )
    candidate_timeout_s: float = Field(
        60.0, gt=0, description="wall-clock limit of the trial run, s"
    )
    # HTTP control surface
    http_host: str = Field("127.0.0.1", description="control-surface bind address")
    http_port: int = Field(
        8000, ge=0, le=65535, description="control-surface port (0 = any free port)"
    )
    # Never a flag: a token on the command line shows in `ps`.
    api_token: SecretStr | None = Field(
        None,
        description="bearer token of every mutating call, at least 8 characters",
        json_schema_extra=ENV_ONLY,
    )
    allowed_hosts: Annotated[tuple[str, ...], NoDecode] = Field(
        (),
        description="Host names the control page is opened by besides loopback and "
        "--http-host, comma-separated; others get 400 (DNS-rebinding guard; * = any)",
    )
    header_timeout_s: float = Field(
        10.0, gt=0, description="time a client has to send its request's headers, s"
    )
    max_event_streams: int = Field(32, ge=1, description="concurrent /events subscribers")
    insecure_local: bool = Field(False, description="allow running without DIFFUSELOCO_API_TOKEN")
    # Inference
    server_id: str = Field(
        default_factory=_default_server_id,
        description="id in replies and the liveliness token (default: random)",
    )
    max_batch: int = Field(32, ge=1, le=4096, description="most requests per ORT call")
    max_wait_ms: float = Field(
        1.0, ge=0.0, le=1000.0, description="how long a batch waits for company, ms"
    )
    queue_size: int = Field(256, ge=1, description="bounded request queue; beyond it OVERLOADED")
    workers: int = Field(1, ge=1, le=64, description="inference worker threads")
    threads: int = Field(1, ge=0, description="ORT intra-op threads (0 = ORT default)")
    inter_op_threads: int = Field(1, ge=0, description="ORT inter-op threads")
    providers: Annotated[tuple[str, ...], NoDecode] = Field(
        ("cpu",), description="execution providers in preference order, e.g. cuda,cpu"
    )
    graph_optimization: Literal["disable", "basic", "extended", "all"] = Field(
        "all", description="ORT graph optimization level"
    )
    warmup_runs: int = Field(3, ge=0, description="inference runs on a model before it serves")
    backend: Literal["onnxruntime", "iree"] = Field(
        "onnxruntime",
        description="what runs the checkpoint: ONNX Runtime, or the graph compiled by IREE "
        "(needs the iree extra)",
    )
    iree_batch_sizes: Annotated[tuple[int, ...], NoDecode] = Field(
        (1,),
        description="batch sizes compiled for --backend iree, comma-separated, 1 among them "
        "(larger batches run in pieces of these)",
    )
    iree_cache_dir: str = Field(
        "", description="where --backend iree keeps compiled checkpoints (default ~/.cache)"
    )
    seed: int = Field(0, ge=0, description="base seed of the per-robot noise generators")
    deadline_slack_ms: float = Field(
        0.0, ge=0.0, description="tolerated robot/server clock skew, ms"
    )
    realtime_priority: int = Field(
        0,
        ge=0,
        le=99,
        description="run the server under SCHED_FIFO at this priority, 1-99 "
        "(needs CAP_SYS_NICE; 0 = off)",
    )

    @field_validator("providers", mode="before")
    @classmethod
    def _split_providers(cls, value: object) -> object:
        if isinstance(value, str):
            value = tuple(p.strip().lower() for p in value.split(",") if p.strip())
        return value

    @field_validator("iree_batch_sizes", mode="before")
    @classmethod
    def _split_batch_sizes(cls, value: object) -> object:
        if isinstance(value, str):
            value = tuple(int(b) for b in value.split(",") if b.strip())
        return value

    @field_validator("allowed_hosts", mode="before")
    @classmethod
    def _split_hosts(cls, value: object) -> object:
        if isinstance(value, str):
            value = tuple(h.strip() for h in value.split(",") if h.strip())
        return value

    @field_validator("providers")
    @classmethod
    def _known_providers(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        from server.engine import PROVIDERS

        unknown = [p for p in value if p not in PROVIDERS]
        if unknown or not value:
            raise ValueError(
                f"`providers` must be a non-empty list from {list(PROVIDERS)}. Got {list(value)}."
            )
        return value

    @field_validator("server_id")
    @classmethod
    def _valid_server_id(cls, value: str) -> str:
        return validate_id(value, "server_id")

    @field_validator("api_token")
    @classmethod
    def _non_empty_token(cls, value: SecretStr | None) -> SecretStr | None:
        if value is None:
            return None
        # A token read from a secret file ends in a newline that no Authorization header can
        # carry: strip the ends, and refuse whitespace inside, which no header could match either.
        token = value.get_secret_value().strip()
        if not token:
            return None
        if len(token) < 8:
            raise ValueError("`api_token` must be at least 8 characters.")
        if any(c.isspace() for c in token):
            raise ValueError("`api_token` must not contain whitespace.")
        return SecretStr(token)

    @model_validator(mode="after")
    def _token_or_insecure(self) -> ServerSettings:
        if self.api_token is None and not self.insecure_local:
            raise ValueError(
                "`api_token` is not set (env DIFFUSELOCO_API_TOKEN): the control surface changes goals "
                "and checkpoints, so it needs a token. Pass --insecure-local to run without one on a "
                "trusted machine."
            )
        # Build the component configs now so a bad value fails here, naming its field.
        self.engine_config()
        self.probe_config()
        self.service_config()
        return self

    # Component configs -----------------------------------------------------------------------

    def engine_config(self) -> EngineConfig:
        from server.engine import EngineConfig

        return EngineConfig(
            providers=self.providers,
            intra_op_threads=self.threads,
            inter_op_threads=self.inter_op_threads,
            graph_optimization=self.graph_optimization,
            warmup_runs=self.warmup_runs,
            backend=self.backend,
            iree_batch_sizes=self.iree_batch_sizes,
            iree_cache_dir=self.iree_cache_dir,
        )

    def probe_config(self) -> ProbeConfig:
        from server.checkpoint_probe import ProbeConfig

        return ProbeConfig(
            max_memory_mb=self.candidate_max_memory_mb,
            max_latency_ms=self.candidate_max_latency_ms,
            timeout_s=self.candidate_timeout_s,
        )

    def service_config(self) -> ServiceConfig:
        from server.inference_service import ServiceConfig

        return ServiceConfig(
            server_id=self.server_id,
            max_batch=self.max_batch,
            max_wait_ms=self.max_wait_ms,
            queue_size=self.queue_size,
            workers=self.workers,
            seed=self.seed,
            deadline_slack_ms=self.deadline_slack_ms,
        )

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * 1024 * 1024)

    @property
    def auth_required(self) -> bool:
        """True when mutating routes check the bearer token (always, once a token is set)."""
        return self.api_token is not None
