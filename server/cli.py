"""`diffuseloco serve`: the inference server with its control surface.

    DIFFUSELOCO_API_TOKEN=... diffuseloco serve --checkpoint walk.onnx --checkpoint-dir checkpoints \
        --http-port 8000 --zenoh-listen tcp/0.0.0.0:7447
    diffuseloco serve --checkpoint runs/x/model.onnx --insecure-local   # laptop, no token
    diffuseloco serve --config-file serve.toml                           # settings from a file

Every flag also reads an environment variable `DIFFUSELOCO_<FLAG>` and a key of the config file
(flags win, then the environment); the settings are declared once, in server.config.ServerSettings.
"""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

from protocol.settings import add_arguments, from_args
from server.config import ServerSettings

logger = logging.getLogger(__name__)


def register(sub: Any) -> None:
    parser = sub.add_parser(
        "serve",
        help="run the inference server (Zenoh queryable + HTTP control surface)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser, ServerSettings)
    parser.set_defaults(func=serve)


def serve(args: argparse.Namespace) -> int:
    from server.errors import ServerError
    from server.runner import run_server

    settings = from_args(args)
    try:
        return run_server(settings, handle_signals=True)
    except ServerError as exc:
        print(f"diffuseloco serve: {exc.reason}", file=sys.stderr)
        return 2
