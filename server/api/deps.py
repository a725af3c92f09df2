"""Typed dependencies: the server's parts and bearer-token auth, injected per request.

Nothing is a module-level singleton: `create_app(context)` stores the context on `app.state`, so
tests can build as many apps as they like.
"""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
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


def require_token(
    settings: SettingsDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 without a bearer token, 403 with a wrong one; a no-op only under --insecure-local."""
    if settings.api_token is None:
        return
    if credentials is None or not credentials.credentials:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "missing bearer token",
            headers={"WWW-Authenticate": "Bearer"},
        )
    expected = settings.api_token.get_secret_value().encode()
    if not hmac.compare_digest(credentials.credentials.encode(), expected):
        raise HTTPException(status.HTTP_403_FORBIDDEN, "wrong bearer token")


TokenDep = Annotated[None, Depends(require_token)]
