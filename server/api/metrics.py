"""Prometheus exposition of this server's own registry."""

from __future__ import annotations

from fastapi import APIRouter, Response
from prometheus_client import CONTENT_TYPE_LATEST

from server.api.deps import ContextDep

router = APIRouter(tags=["metrics"])


@router.get("/metrics", response_class=Response)
def metrics(context: ContextDep) -> Response:
    """Requests, errors by code, batch sizes, queue and inference latency histograms."""
    context.metrics.queue_depth.set(context.service.queue_depth())
    return Response(context.metrics.render(), media_type=CONTENT_TYPE_LATEST)
