"""The history length h the active checkpoint was trained with, as the robot learns it.

The server refuses a request whose h differs from its active checkpoint's (`MODEL_MISMATCH`), and a
checkpoint swap may change h, so the robot takes h from the active checkpoint's info
(`metadata["history"]`) instead of trusting its own setting. The slot is pure bookkeeping (no Zenoh,
thread-safe): the transport offers what the server said, the control loop reads it every tick.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

from protocol.checkpoint_metadata import CheckpointMetadataError, check_history
from protocol.codec import MAX_HISTORY

logger = logging.getLogger(__name__)


def parse_history(metadata: object) -> int | None:
    """`metadata["history"]` when it is an int in 1..MAX_HISTORY, else None."""
    raw = metadata.get("history") if isinstance(metadata, dict) else None
    try:
        return check_history(raw)
    except CheckpointMetadataError:
        return None


@dataclass(frozen=True)
class ActiveHistory:
    """The checkpoint that said it, and its h."""

    checkpoint_id: str
    history: int


class CheckpointHistory:
    """The h of the active checkpoint, once a checkpoint info has named a valid one."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._active: ActiveHistory | None = None
        self._refused_for: str | None = None  # warn once per checkpoint, not on every re-ask

    def get(self) -> ActiveHistory | None:
        with self._lock:
            return self._active

    def offer(self, checkpoint_id: str, metadata: object) -> None:
        """Learn h from a checkpoint's metadata; a missing or bad value is logged and ignored."""
        history = parse_history(metadata)
        with self._lock:
            if history is not None:
                self._active = ActiveHistory(checkpoint_id, history)
                return
            refused_before = self._refused_for == checkpoint_id
            self._refused_for = checkpoint_id
        if not refused_before:
            raw = metadata.get("history") if isinstance(metadata, dict) else None
            logger.warning(
                "checkpoint %s names no valid history (%r, want an int in 1..%d); ignored",
                checkpoint_id,
                raw,
                MAX_HISTORY,
            )
