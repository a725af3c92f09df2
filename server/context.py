"""The running server's parts, shared by the HTTP routes (through `server.api.deps`)."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from server.checkpoints import CheckpointRegistry
from server.config import ServerSettings
from server.fleet import Fleet
from server.inference_service import InferenceService
from server.metrics import ServerMetrics


@dataclass
class ServerContext:
    settings: ServerSettings
    registry: CheckpointRegistry
    service: InferenceService
    fleet: Fleet
    metrics: ServerMetrics
    stopping: threading.Event = field(default_factory=threading.Event)
    started_at: float = field(default_factory=time.time)

    def readiness(self) -> list[str]:
        """Reasons the server is not ready; empty when it is."""
        reasons = []
        if self.registry.active is None:
            reasons.append("no active checkpoint")
        if not self.service.zenoh_up:
            reasons.append("zenoh session is not up")
        if self.stopping.is_set():
            reasons.append("shutting down")
        return reasons
