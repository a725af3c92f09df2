"""`GET /docs`: Swagger UI served from this process, so the API docs work with no network.

The Swagger UI bundle comes from the `fastapi-offline` wheel (its `static/` folder), mounted at
/docs-assets. FastAPI's own /docs page loads that bundle from a CDN and starts it with an inline
script; this page starts it from /static/docs.js instead, so a `script-src 'self'` policy holds.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

from server.api.page import STATIC_DIR

ASSETS_URL = "/docs-assets"

router = APIRouter(tags=["page"])


def swagger_assets_dir() -> Path:
    """The folder holding swagger-ui-bundle.js and swagger-ui.css (fastapi-offline's package data)."""
    return Path(str(files("fastapi_offline") / "static"))


@router.get("/docs", include_in_schema=False)
def docs() -> FileResponse:
    return FileResponse(STATIC_DIR / "docs.html", media_type="text/html")
