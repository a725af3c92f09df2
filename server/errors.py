"""The server's own error hierarchy. Protocol errors (`protocol.ProtocolError`) stay separate.

Each error carries a short `reason` meant for an operator; the HTTP layer maps classes to status
codes (`server.api.app`), so nothing here knows about HTTP.
"""

from __future__ import annotations

import errno


class ServerError(Exception):
    """Base class of every error the server raises on purpose."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class CheckpointError(ServerError):
    """A checkpoint that fails validation: unreadable, wrong signature, bad metadata, bad output."""


class CheckpointNotFound(ServerError):
    """No checkpoint of that name in the registry directory."""


class CheckpointExists(ServerError):
    """An upload would overwrite an existing checkpoint."""


class BadCheckpointName(ServerError):
    """A name that breaks the naming rule or would escape the checkpoint directory."""


class UploadTooLarge(ServerError):
    """An upload over the configured size limit; nothing was kept."""


class StorageError(ServerError):
    """The checkpoint directory cannot be written. `full` tells disk-full from read-only/denied."""

    def __init__(self, reason: str, *, full: bool) -> None:
        super().__init__(reason)
        self.full = full

    @classmethod
    def from_os_error(cls, exc: OSError, what: str) -> StorageError:
        full = exc.errno in (errno.ENOSPC, errno.EDQUOT)
        kind = "disk full" if full else "storage unavailable"
        return cls(f"{what}: {kind} ({exc.strerror or exc})", full=full)
