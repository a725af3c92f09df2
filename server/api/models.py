"""Pydantic models at the HTTP boundary."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from protocol.go1 import HOME_TRUNK_HEIGHT
from protocol.messages import CheckpointInfo


class HealthOut(BaseModel):
    status: str = "ok"


class ReadyOut(BaseModel):
    ready: bool
    reasons: list[str]


class GoalIn(BaseModel):
    """A commanded goal; each value must lie in the active checkpoint's `goal_ranges`."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"example": {"vx": 0.5, "yaw_rate": 0.0, "height": HOME_TRUNK_HEIGHT}},
    )
    vx: float = Field(allow_inf_nan=False, description="forward velocity, m/s")
    yaw_rate: float = Field(allow_inf_nan=False, description="rad/s")
    height: float = Field(allow_inf_nan=False, description="base height, m")


class GoalOut(BaseModel):
    robot_id: str
    vx: float
    yaw_rate: float
    height: float
    seq: int
    issued_at: float


class CheckpointOut(BaseModel):
    name: str
    checkpoint_id: str
    size_bytes: int
    metadata: dict[str, Any]
    active: bool

    @classmethod
    def of(cls, info: CheckpointInfo) -> CheckpointOut:
        return cls(
            name=info.name,
            checkpoint_id=info.checkpoint_id,
            size_bytes=info.size_bytes,
            metadata=info.metadata,
            active=info.active,
        )


class ActiveCheckpointOut(BaseModel):
    name: str
    checkpoint_id: str
    metadata: dict[str, Any]
    providers: list[str]


class StatusOut(BaseModel):
    server_id: str
    package_version: str
    protocol_version: int
    uptime_s: float
    ready: bool
    reasons: list[str]
    auth_required: bool
    zenoh_prefix: str
    queue_depth: int
    active_checkpoint: ActiveCheckpointOut | None
    robots: list[dict[str, Any]]
