"""Build the FastAPI app over a `ServerContext`; map server errors to HTTP statuses."""

from __future__ import annotations

from fastapi import FastAPI, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from protocol.version import PACKAGE_VERSION
from server.api import checkpoints, docs, events, health, metrics, page, robots
from server.api.docs import ASSETS_URL, swagger_assets_dir
from server.api.page import STATIC_DIR
from server.api.security import SecurityMiddleware
from server.context import ServerContext
from server.errors import (
    BadCheckpointName,
    CheckpointError,
    CheckpointExists,
    CheckpointNotFound,
    ServerError,
    StorageError,
    UploadTooLarge,
)

_STATUS: tuple[tuple[type[ServerError], int], ...] = (
    (BadCheckpointName, status.HTTP_400_BAD_REQUEST),
    (CheckpointNotFound, status.HTTP_404_NOT_FOUND),
    (CheckpointExists, status.HTTP_409_CONFLICT),
    (UploadTooLarge, status.HTTP_413_CONTENT_TOO_LARGE),
    (CheckpointError, status.HTTP_422_UNPROCESSABLE_CONTENT),
)


def _status_of(exc: ServerError) -> int:
    if isinstance(exc, StorageError):
        return (
            status.HTTP_507_INSUFFICIENT_STORAGE
            if exc.full
            else status.HTTP_503_SERVICE_UNAVAILABLE
        )
    for cls, code in _STATUS:
        if isinstance(exc, cls):
            return code
    return status.HTTP_500_INTERNAL_SERVER_ERROR


def create_app(context: ServerContext) -> FastAPI:
    """The control surface for one running server."""
    app = FastAPI(
        title="diffuseloco control surface",
        version=PACKAGE_VERSION,
        description="Goals, checkpoints and live status of a DiffuseLoco inference server. "
        "Mutating calls need `Authorization: Bearer $DIFFUSELOCO_API_TOKEN`.",
        docs_url=None,  # server.api.docs serves /docs from local assets instead of a CDN
        redoc_url=None,
    )
    app.state.context = context

    @app.exception_handler(ServerError)
    async def _server_error(_: Request, exc: ServerError) -> JSONResponse:
        return JSONResponse({"detail": exc.reason}, status_code=_status_of(exc))

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_: Request, exc: RequestValidationError) -> JSONResponse:
        # FastAPI's default handler echoes each bad `input`: a NaN or Infinity in the body cannot
        # be rendered as JSON (a 500), and a large body would be sent back whole. Keep where and
        # why (`loc`, `msg`, `type`), drop the input and its context.
        errors = [{k: v for k, v in e.items() if k not in ("input", "ctx")} for e in exc.errors()]
        return JSONResponse(
            {"detail": jsonable_encoder(errors)},
            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT,
        )

    # Outermost: Host check, streamed body limits and the upload token run before any route.
    app.add_middleware(SecurityMiddleware, settings=context.settings)
    for module in (health, robots, checkpoints, metrics, events, page, docs):
        app.include_router(module.router)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.mount(ASSETS_URL, StaticFiles(directory=swagger_assets_dir()), name="docs-assets")
    return app
