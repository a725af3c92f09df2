"""`diffuseloco serve`: the inference server with its control surface.

    DIFFUSELOCO_API_TOKEN=... diffuseloco serve --checkpoint walk.onnx --checkpoint-dir checkpoints \
        --http-port 8000 --zenoh-listen tcp/0.0.0.0:7447
    diffuseloco serve --checkpoint runs/x/model.onnx --insecure-local   # laptop, no token

Every flag also reads an environment variable `DIFFUSELOCO_<FLAG>` (flags win).
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

from protocol.session import add_zenoh_arguments

logger = logging.getLogger(__name__)

# flag dest -> settings field (None for the same name)
_FLAGS: dict[str, str] = {
    "checkpoint": "checkpoint",
    "checkpoint_dir": "checkpoint_dir",
    "http_host": "http_host",
    "http_port": "http_port",
    "insecure_local": "insecure_local",
    "server_id": "server_id",
    "max_batch": "max_batch",
    "max_wait_ms": "max_wait_ms",
    "queue_size": "queue_size",
    "workers": "workers",
    "threads": "threads",
    "inter_op_threads": "inter_op_threads",
    "providers": "providers",
    "graph_optimization": "graph_optimization",
    "max_upload_mb": "max_upload_mb",
    "seed": "seed",
    "deadline_slack_ms": "deadline_slack_ms",
    "realtime_priority": "realtime_priority",
    "allowed_hosts": "allowed_hosts",
    "header_timeout_s": "header_timeout_s",
    "max_event_streams": "max_event_streams",
    "candidate_max_memory_mb": "candidate_max_memory_mb",
    "candidate_max_latency_ms": "candidate_max_latency_ms",
    "candidate_timeout_s": "candidate_timeout_s",
    "zenoh_mode": "zenoh_mode",
    "zenoh_connect": "zenoh_connect",
    "zenoh_listen": "zenoh_listen",
    "zenoh_config": "zenoh_config",
    "zenoh_prefix": "zenoh_prefix",
}


def register(sub: Any) -> None:
    parser = sub.add_parser(
        "serve",
        help="run the inference server (Zenoh queryable + HTTP control surface)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = parser.add_argument
    add(
        "--checkpoint",
        help="checkpoint name in --checkpoint-dir, or a path to import (used when no ACTIVE record)",
    )
    add("--checkpoint-dir", help="checkpoint directory (default: checkpoints)")
    add("--http-host", help="control-surface bind address (default 127.0.0.1)")
    add("--http-port", type=int, help="control-surface port (default 8000; 0 = any free port)")
    add(
        "--insecure-local",
        action="store_true",
        default=None,
        help="allow running without DIFFUSELOCO_API_TOKEN",
    )
    add("--server-id", help="id in replies and the liveliness token (default: random)")
    add("--max-batch", type=int, help="most requests per ORT call (default 32)")
    add("--max-wait-ms", type=float, help="how long a batch waits for company (default 1.0)")
    add("--queue-size", type=int, help="bounded request queue; beyond it OVERLOADED (default 256)")
    add("--workers", type=int, help="inference worker threads (default 1)")
    add("--threads", type=int, help="ORT intra-op threads (default 1)")
    add("--inter-op-threads", type=int, help="ORT inter-op threads (default 1)")
    add("--providers", help="execution providers in preference order, e.g. cuda,cpu (default cpu)")
    add("--graph-optimization", choices=("disable", "basic", "extended", "all"))
    add("--max-upload-mb", type=float, help="checkpoint upload limit (default 256)")
    add("--seed", type=int, help="base seed of the per-robot noise generators (default 0)")
    add("--deadline-slack-ms", type=float, help="tolerated robot/server clock skew (default 0)")
    add(
        "--realtime-priority",
        type=int,
        help="run the server under SCHED_FIFO at this priority, 1-99 (needs CAP_SYS_NICE; default 0 = off)",
    )
    add(
        "--allowed-hosts",
        help="Host names the control page is opened by besides loopback and --http-host, "
        "comma-separated; others get 400 (DNS-rebinding guard; * = any)",
    )
    add("--header-timeout-s", type=float, help="time a client has to send its headers (default 10)")
    add("--max-event-streams", type=int, help="concurrent /events subscribers (default 32)")
    add(
        "--candidate-max-memory-mb",
        type=int,
        help="address-space limit of a new checkpoint's trial run (default 1024)",
    )
    add(
        "--candidate-max-latency-ms",
        type=float,
        help="slowest batch-1 inference a new checkpoint may take in its trial run (default 250)",
    )
    add("--candidate-timeout-s", type=float, help="wall-clock limit of the trial run (default 60)")
    add_zenoh_arguments(parser)
    parser.set_defaults(func=serve)


def serve(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from server.config import ServerSettings
    from server.errors import ServerError
    from server.runner import run_server

    overrides = {
        field: getattr(args, dest)
        for dest, field in _FLAGS.items()
        if getattr(args, dest, None) is not None
    }
    try:
        settings = ServerSettings(**overrides)
    except ValidationError as exc:
        for error in exc.errors():
            where = ".".join(str(p) for p in error["loc"]) or "settings"
            print(f"diffuseloco serve: {where}: {error['msg']}", file=sys.stderr)
        return 2
    try:
        return run_server(settings, handle_signals=True)
    except ServerError as exc:
        print(f"diffuseloco serve: {exc.reason}", file=sys.stderr)
        return 2
