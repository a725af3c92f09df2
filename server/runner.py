"""Start the whole server (checkpoint registry, Zenoh service, uvicorn) in this process.

    from server.config import ServerSettings
    from server.runner import start_server

    settings = ServerSettings(checkpoint="walk.onnx", insecure_local=True, http_port=0,
                              zenoh_listen="tcp/127.0.0.1:7447")
    with start_server(settings) as running:      # returns once HTTP and Zenoh are up
        print(running.http_url, running.context.registry.active)

`run_server(settings, stop_event)` blocks until `stop_event` is set (or SIGINT/SIGTERM when
`handle_signals=True`, as `diffuseloco serve` does); shutdown stops HTTP, answers queued queries,
then undeclares the Zenoh entities and closes the session.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import uvicorn

from protocol.session import open_session
from server.api import create_app
from server.api.header_timeout import header_timeout_protocol
from server.checkpoints import ActiveModel, CheckpointRegistry
from server.config import ServerSettings
from server.context import ServerContext
from server.errors import ServerError
from server.event_bus import EventBus
from server.fleet import Fleet
from server.inference_service import InferenceService
from server.metrics import ServerMetrics

logger = logging.getLogger(__name__)

GOALS_FILE = "GOALS.json"
STARTUP_TIMEOUT_S = 30.0


@dataclass
class RunningServer:
    """Handle on a started server: where it listens and its parts (for tests and demos)."""

    context: ServerContext
    host: str
    port: int

    @property
    def http_url(self) -> str:
        return f"http://{self.host}:{self.port}"


def _warn_if_insecure(settings: ServerSettings, port: int) -> None:
    if settings.api_token is None:
        logger.warning(
            "!!! --insecure-local: the control surface on %s:%d accepts goal and checkpoint changes "
            "from ANYONE who can reach it, without a token. Never expose this port. !!!",
            settings.http_host,
            port,
        )


def build_registry(
    settings: ServerSettings, fleet: Fleet, metrics: ServerMetrics
) -> CheckpointRegistry:
    """The registry with its activation hook (metrics + `/events`), restored from disk/flags."""

    def on_activate(model: ActiveModel) -> None:
        metrics.swaps.inc()
        fleet.publish(
            "checkpoint",
            {
                "name": model.name,
                "checkpoint_id": model.checkpoint_id,
                "goal_ranges": model.engine.goal_ranges,
                "default_goal": model.engine.metadata["default_goal"],
            },
        )

    registry = CheckpointRegistry(
        settings.checkpoint_dir,
        settings.engine_config(),
        settings.max_upload_bytes,
        on_activate,
        settings.probe_config(),
    )
    registry.restore(settings.checkpoint)
    if registry.active is None:
        logger.warning("no checkpoint active: inference answers NO_MODEL until one is activated")
    return registry


@contextmanager
def start_server(settings: ServerSettings) -> Iterator[RunningServer]:
    """Run the server for the duration of the `with` block. Raises ServerError on a bad start."""
    metrics = ServerMetrics()
    # Goals live beside the checkpoints' ACTIVE record: both are the server's state to survive.
    fleet = Fleet(
        goals_path=Path(settings.checkpoint_dir) / GOALS_FILE,
        events=EventBus(settings.max_event_streams),
    )
    registry = build_registry(settings, fleet, metrics)
    with open_session(settings.zenoh()) as session:
        service = InferenceService(
            session, settings.keys(), registry, settings.service_config(), metrics, fleet
        )
        service.start()
        context = ServerContext(settings, registry, service, fleet, metrics)
        server = uvicorn.Server(
            uvicorn.Config(
                create_app(context),
                host=settings.http_host,
                port=settings.http_port,
                log_config=None,
                access_log=False,
                timeout_graceful_shutdown=2,
                lifespan="off",
                http=header_timeout_protocol(settings.header_timeout_s),
            )
        )
        thread = threading.Thread(target=server.run, name="uvicorn", daemon=True)
        try:
            thread.start()
            deadline = time.monotonic() + STARTUP_TIMEOUT_S
            while not server.started:
                if not thread.is_alive() or time.monotonic() > deadline:
                    raise ServerError(
                        f"HTTP server did not start on {settings.http_host}:{settings.http_port}"
                    )
                time.sleep(0.01)
            port = server.servers[0].sockets[0].getsockname()[1]
            _warn_if_insecure(settings, port)
            logger.info(
                "control surface on http://%s:%d (server id %s)",
                settings.http_host,
                port,
                settings.server_id,
            )
            yield RunningServer(context, settings.http_host, port)
        finally:
            context.stopping.set()
            fleet.events.close_all()  # open /events streams end now, not at their next ping
            server.should_exit = True
            thread.join(10.0)
            service.stop()
            logger.info("server %s stopped", settings.server_id)


def set_realtime_priority(priority: int) -> None:
    """Put this thread, and every thread it starts from now on, under SCHED_FIFO `priority`.

    Called before the Zenoh session and the workers exist, so that they inherit it: on a shared
    computer a request then waits for nothing but the machine itself. Raises ServerError when
    the system refuses (no CAP_SYS_NICE; in a container grant it with `cap_add: [SYS_NICE]`).
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:  # AttributeError: not Linux
        raise ServerError(
            f"could not switch to SCHED_FIFO priority {priority}: {exc} "
            "(needs root or CAP_SYS_NICE; run without --realtime-priority otherwise)"
        ) from exc
    logger.info("running under SCHED_FIFO priority %d", priority)


def run_server(
    settings: ServerSettings,
    stop_event: threading.Event | None = None,
    *,
    handle_signals: bool = False,
) -> int:
    """Serve until `stop_event` is set (and on SIGINT/SIGTERM if `handle_signals`). Returns 0.

    `settings.realtime_priority` > 0 switches the calling process to SCHED_FIFO first (see
    `set_realtime_priority`); `start_server` alone never changes scheduling.
    """
    if settings.realtime_priority:
        set_realtime_priority(settings.realtime_priority)
    stop_event = stop_event or threading.Event()
    if handle_signals:

        def _stop(signum: int, _frame: object) -> None:
            logger.info("received %s, shutting down", signal.Signals(signum).name)
            stop_event.set()

        signal.signal(signal.SIGINT, _stop)
        signal.signal(signal.SIGTERM, _stop)
    with start_server(settings):
        while not stop_event.wait(0.2):
            pass
    return 0
