"""Liveness, readiness and status (read-only, no secrets)."""

from __future__ import annotations

import time

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from protocol.version import PACKAGE_VERSION, PROTOCOL_VERSION
from server.api.deps import ContextDep
from server.api.models import ActiveCheckpointOut, HealthOut, ReadyOut, StatusOut

router = APIRouter(tags=["health"])


@router.get("/health")
def health() -> HealthOut:
    """The process is up and answering HTTP."""
    return HealthOut()


@router.get("/ready", response_model=ReadyOut, responses={503: {"model": ReadyOut}})
def ready(context: ContextDep) -> JSONResponse:
    """200 once a checkpoint is active and the Zenoh side is serving; 503 with the reasons otherwise."""
    reasons = context.readiness()
    body = ReadyOut(ready=not reasons, reasons=reasons)
    return JSONResponse(body.model_dump(), status_code=503 if reasons else 200)


@router.get("/status")
def status(context: ContextDep) -> StatusOut:
    """Server id, active checkpoint with its metadata, and every robot seen."""
    active = context.registry.active
    reasons = context.readiness()
    return StatusOut(
        server_id=context.settings.server_id,
        package_version=PACKAGE_VERSION,
        protocol_version=PROTOCOL_VERSION,
        uptime_s=time.time() - context.started_at,
        ready=not reasons,
        reasons=reasons,
        auth_required=context.settings.auth_required,
        zenoh_prefix=context.settings.zenoh_prefix,
        queue_depth=context.service.queue_depth(),
        active_checkpoint=None
        if active is None
        else ActiveCheckpointOut(
            name=active.name,
            checkpoint_id=active.checkpoint_id,
            metadata=active.engine.metadata,
            providers=active.engine.providers,
        ),
        robots=context.fleet.robots(),
    )
