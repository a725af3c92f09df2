"""The operator page: static HTML + JS, no build step, no CDN; and the robot it draws."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter
from fastapi.responses import FileResponse

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"

router = APIRouter(tags=["page"])


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html")


@router.get("/robot-model")
def robot_model() -> dict[str, Any]:
    """The Go1's bodies, hinges and primitive geoms from its MJCF (`sim.robot_geometry`): the page
    poses them from telemetry's base pose and joint angles."""
    from sim.robot_geometry import robot_geometry  # mujoco, only when the page asks

    return robot_geometry()
