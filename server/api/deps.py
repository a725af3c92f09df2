"""Typed dependencies: the server's parts and bearer-token auth, injected per request.

Nothing is a module-level singleton: `create_app(context)` stores the context on `app.state`, so
tests can build as many apps as they like.
"""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from server.checkpoints import CheckpointRegistry
from server.config import ServerSettings
from server.context import ServerContext
from server.fleet import Fleet
from server.inference_service import InferenceService


def get_context(request: Request) -> ServerContext:
    return request.app.state.context


ContextDep = Annotated[ServerContext, Depends(get_context)]


def get_settings(context: ContextDep) -> ServerSettings:
    return context.settings


def get_service(context: ContextDep) -> InferenceService:
    return context.service


def get_registry(context: ContextDep) -> CheckpointRegistry:
    return context.registry


def get_fleet(context: ContextDep) -> Fleet:
    return context.fleet


SettingsDep = Annotated[ServerSettings, Depends(get_settings)]
ServiceDep = Annotated[InferenceService, Depends(get_service)]
RegistryDep = Annotated[CheckpointRegistry, Depends(get_registry)]
FleetDep = Annotated[Fleet, Depends(get_fleet)]

_bearer = HTTPBearer(auto_error=False, description="DIFFUSELOCO_API_TOKEN")


def bearer_problem(
    settings: ServerSettings, authorization: str | None
) -> tuple[int, str, tuple[tuple[bytes, bytes], ...]] | None:
    """(status, detail, headers) refusing this Authorization header, or None when it passes.
    401 without a bearer token, 403 with a wrong one; always None under --insecure-local.
    Shared by `require_token` and the upload guard that runs before the body is read."""
    if settings.api_token is None:
        return None
    scheme, _, token = (authorization or "").partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        return 401, "missing bearer token", ((b"www-authenticate", b"Bearer"),)
    expected = settings.api_token.get_secret_value().encode()
    if not hmac.compare_digest(token.strip().encode(), expected):
        return 403, "wrong bearer token", ()
    return None


def require_token(
    settings: SettingsDep,
    request: Request,
    _: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """The route-level check (`_bearer` declares the scheme in the OpenAPI document)."""
    problem = bearer_problem(settings, request.headers.get("authorization"))
    if problem is not None:
        code, detail, headers = problem
        raise HTTPException(code, detail, headers={k.decode(): v.decode() for k, v in headers})


TokenDep = Annotated[None, Depends(require_token)]
