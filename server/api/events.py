"""`GET /events`: server-sent events with telemetry, goals and checkpoint activations.

Events: `hello` (a snapshot: active checkpoint and goal ranges, robots), `telemetry` (throttled per
robot), `goal`, `checkpoint`. Each subscriber has a bounded buffer; a slow browser loses old events,
never slows the server.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from server.api.deps import ContextDep
from server.context import ServerContext

router = APIRouter(tags=["events"])
POLL_S = 0.05
HEARTBEAT_S = 10.0


def checkpoint_event(context: ServerContext) -> dict[str, Any]:
    active = context.registry.active
    if active is None:
        return {"name": None, "checkpoint_id": None, "goal_ranges": None, "default_goal": None}
    return {
        "name": active.name,
        "checkpoint_id": active.checkpoint_id,
        "goal_ranges": active.engine.goal_ranges,
        "default_goal": active.engine.metadata["default_goal"],
    }


def _frame(kind: str, data: dict[str, Any]) -> str:
    return f"event: {kind}\ndata: {json.dumps(data)}\n\n"


@router.get("/events", response_class=StreamingResponse)
async def events(request: Request, context: ContextDep) -> StreamingResponse:
    """A text/event-stream of what the page shows live."""
    subscription = context.fleet.subscribe()

    async def stream() -> AsyncIterator[str]:
        try:
            hello = {
                "server_id": context.settings.server_id,
                "checkpoint": checkpoint_event(context),
            }
            hello["robots"] = context.fleet.robots()
            yield _frame("hello", hello)
            last_beat = time.monotonic()
            while not context.stopping.is_set() and not await request.is_disconnected():
                for kind, data in subscription.drain():
                    yield _frame(kind, data)
                if time.monotonic() - last_beat > HEARTBEAT_S:
                    last_beat = time.monotonic()
                    yield ": ping\n\n"
                await asyncio.sleep(POLL_S)
        finally:
            context.fleet.unsubscribe(subscription)

    return StreamingResponse(
        stream(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
