"""List, upload and activate checkpoints. Mutations need the bearer token."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Form, UploadFile

from server.api.deps import RegistryDep, TokenDep
from server.api.models import CheckpointOut

router = APIRouter(prefix="/checkpoints", tags=["checkpoints"])
_CHUNK = 1024 * 1024


@router.get("")
def list_checkpoints(registry: RegistryDep) -> list[CheckpointOut]:
    """Every checkpoint in the directory with its id (sha256 prefix) and metadata."""
    return [CheckpointOut.of(info) for info in registry.list()]


@router.post(
    "",
    status_code=201,
    responses={
        400: {"description": "bad name"},
        409: {"description": "name exists"},
        413: {"description": "over the size limit"},
        503: {"description": "directory not writable"},
        507: {"description": "disk full"},
    },
)
def upload_checkpoint(
    _: TokenDep,
    registry: RegistryDep,
    file: Annotated[UploadFile, File(description="the .onnx checkpoint")],
    name: Annotated[str | None, Form(description="stored name; defaults to the file name")] = None,
) -> CheckpointOut:
    """Store a checkpoint atomically (it is validated when activated)."""
    stored = name or file.filename or ""
    chunks = iter(lambda: file.file.read(_CHUNK), b"")
    return CheckpointOut.of(registry.upload(stored, chunks))


@router.post(
    "/{name}/activate",
    responses={
        400: {"description": "bad name"},
        404: {"description": "no such checkpoint"},
        422: {"description": "checkpoint failed validation; the old one keeps serving"},
    },
)
def activate_checkpoint(name: str, _: TokenDep, registry: RegistryDep) -> CheckpointOut:
    """Validate `name` fully (load, signature, smoke inference) and swap it in atomically."""
    return CheckpointOut.of(registry.activate(name))
