"""Typed server settings: pydantic-settings with env prefix `DIFFUSELOCO_`, overridden by flags.

Precedence: explicit keyword arguments (the CLI passes only flags the user gave) > environment
(`DIFFUSELOCO_HTTP_PORT=8001`, `DIFFUSELOCO_API_TOKEN=...`) > defaults. Defaults run on a laptop with
no GPU. Building settings validates them; errors name the field and the value.
"""

from __future__ import annotations

import logging
import uuid
from pathlib import Path
from typing import Annotated

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from protocol.keys import DEFAULT_PREFIX, KeySpace, validate_id
from protocol.session import ZenohConfig
from server.checkpoint_probe import ProbeConfig
from server.engine import PROVIDERS, EngineConfig
from server.inference_service import ServiceConfig

logger = logging.getLogger(__name__)


def _default_server_id() -> str:
    return f"server-{uuid.uuid4().hex[:8]}"


class ServerSettings(BaseSettings):
    """Everything `diffuseloco serve` can be told."""

    model_config = SettingsConfigDict(env_prefix="DIFFUSELOCO_", extra="ignore", frozen=True)

    # Checkpoints
    checkpoint: str | None = Field(None, description="name in checkpoint_dir or a path to import")
    checkpoint_dir: Path = Path("checkpoints")
    max_upload_mb: float = Field(256.0, gt=0)
    # A candidate's trial run (server.checkpoint_probe) before it may become active
    candidate_max_memory_mb: int = Field(1024, ge=256)
    candidate_max_latency_ms: float = Field(250.0, gt=0)
    candidate_timeout_s: float = Field(60.0, gt=0)
    # HTTP control surface
    http_host: str = "127.0.0.1"
    http_port: int = Field(8000, ge=0, le=65535)  # 0 picks a free port (tests)
    api_token: SecretStr | None = None
    # Host names the page is reached by besides loopback and http_host (DNS-rebinding guard);
    # env: "robots.lab,10.0.0.5"; "*" turns the check off.
    allowed_hosts: Annotated[tuple[str, ...], NoDecode] = ()
    header_timeout_s: float = Field(10.0, gt=0, description="to send a request's headers")
    max_event_streams: int = Field(32, ge=1, description="concurrent /events subscribers")
    insecure_local: bool = False
    # Zenoh
    zenoh_mode: str = "peer"
    zenoh_connect: str = ""
    zenoh_listen: str = ""
    zenoh_config: str | None = None
    zenoh_prefix: str = DEFAULT_PREFIX
    # Inference
    server_id: str = Field(default_factory=_default_server_id)
    max_batch: int = Field(32, ge=1, le=4096)
    max_wait_ms: float = Field(1.0, ge=0.0, le=1000.0)
    queue_size: int = Field(256, ge=1)
    workers: int = Field(1, ge=1, le=64)
    threads: int = Field(1, ge=0, description="ORT intra-op threads (0 = ORT default)")
    inter_op_threads: int = Field(1, ge=0)
    providers: Annotated[tuple[str, ...], NoDecode] = ("cpu",)  # env: "cpu,cuda"
    graph_optimization: str = "all"
    warmup_runs: int = Field(3, ge=0)
    seed: int = 0
    deadline_slack_ms: float = Field(0.0, ge=0.0)
    realtime_priority: int = Field(
        0, ge=0, le=99, description="SCHED_FIFO priority of the whole process (0 = off)"
    )

    @field_validator("providers", mode="before")
    @classmethod
    def _split_providers(cls, value: object) -> object:
        if isinstance(value, str):
            value = tuple(p.strip().lower() for p in value.split(",") if p.strip())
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
        if value is not None and not value.get_secret_value():
            return None
        if value is not None and len(value.get_secret_value()) < 8:
            raise ValueError("`api_token` must be at least 8 characters.")
        return value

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
        self.zenoh()
        KeySpace(self.zenoh_prefix)
        return self

    # Component configs -----------------------------------------------------------------------

    def engine_config(self) -> EngineConfig:
        return EngineConfig(
            providers=self.providers,
            intra_op_threads=self.threads,
            inter_op_threads=self.inter_op_threads,
            graph_optimization=self.graph_optimization,
            warmup_runs=self.warmup_runs,
        )

    def probe_config(self) -> ProbeConfig:
        return ProbeConfig(
            max_memory_mb=self.candidate_max_memory_mb,
            max_latency_ms=self.candidate_max_latency_ms,
            timeout_s=self.candidate_timeout_s,
        )

    def service_config(self) -> ServiceConfig:
        return ServiceConfig(
            server_id=self.server_id,
            max_batch=self.max_batch,
            max_wait_ms=self.max_wait_ms,
            queue_size=self.queue_size,
            workers=self.workers,
            seed=self.seed,
            deadline_slack_ms=self.deadline_slack_ms,
        )

    def zenoh(self) -> ZenohConfig:
        return ZenohConfig.from_strings(
            mode=self.zenoh_mode,
            connect=self.zenoh_connect,
            listen=self.zenoh_listen,
            config_file=self.zenoh_config,
        )

    def keys(self) -> KeySpace:
        return KeySpace(self.zenoh_prefix)

    @property
    def max_upload_bytes(self) -> int:
        return int(self.max_upload_mb * 1024 * 1024)

    @property
    def auth_required(self) -> bool:
        """True when mutating routes check the bearer token (always, once a token is set)."""
        return self.api_token is not None
