"""`GET /events`: server-sent events with telemetry, goals and checkpoint activations.

Events: `hello` (a snapshot: active checkpoint and goal ranges, robots), `telemetry` (throttled per
robot), `goal`, `checkpoint`. Each subscriber has a bounded buffer; a slow browser loses old events,
never slows the server. Streams wait for events (`server.event_bus`), they do not poll, and at most
`max_event_streams` are open at once: one more is answered 503 with Retry-After.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from typing import Any

from fastapi import APIRouter, HTTPException, status
from fastapi.responses import StreamingResponse

from server.api.deps import ContextDep
from server.context import ServerContext
from server.event_bus import TooManySubscribers

router = APIRouter(tags=["events"])
HEARTBEAT_S = 10.0  # a comment line this often keeps proxies from closing a quiet stream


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


@router.get(
    "/events",
    response_class=StreamingResponse,
    responses={503: {"description": "every event-stream slot is taken; retry later"}},
)
async def events(context: ContextDep) -> StreamingResponse:
    """A text/event-stream of what the page shows live."""
    try:
        subscription = context.fleet.events.subscribe(asyncio.get_running_loop())
    except TooManySubscribers as exc:
        raise HTTPException(
            status.HTTP_503_SERVICE_UNAVAILABLE, str(exc), headers={"Retry-After": "5"}
        ) from exc

    async def stream() -> AsyncIterator[str]:
        try:
            hello = {
                "server_id": context.settings.server_id,
                "checkpoint": checkpoint_event(context),
            }
            hello["robots"] = context.fleet.robots()
            yield _frame("hello", hello)
            # Starlette cancels this generator when the client disconnects.
            while not context.stopping.is_set() and not subscription.closed:
                batch = await subscription.next_events(HEARTBEAT_S)
                if not batch:
                    yield ": ping\n\n"
                for kind, data in batch:
                    yield _frame(kind, data)
        finally:
            context.fleet.events.unsubscribe(subscription)

    return StreamingResponse(
        stream(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
