#!/opt/zenoh/bin/python
"""A Zenoh router from the eclipse-zenoh wheel, standing in for the `zenohd` binary.

    zenohd -c /etc/zenoh/router.json5 [-l tcp/127.0.0.1:7447] [-e ENDPOINT] [--no-multicast-scouting]

The options are the subset of zenohd's that compose and scripts/compose_smoke.sh use, with
zenohd's meaning: `-l`/`-e` replace the config file's listen/connect endpoints. The config file
goes through the same zenoh library (and its validation) as the real router, so a key zenohd
rejects is rejected here too. Runs until SIGTERM/SIGINT, then closes the session and exits 0.
"""

import argparse
import json
import logging
import signal
import sys
import threading

import zenoh

logger = logging.getLogger("zenohd-stand-in")


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="zenohd", description=__doc__.splitlines()[0])
    parser.add_argument("-c", "--config", help="zenoh JSON5 config file")
    parser.add_argument("-l", "--listen", action="append", default=[], help="listen endpoint")
    parser.add_argument("-e", "--connect", action="append", default=[], help="connect endpoint")
    parser.add_argument("--no-multicast-scouting", action="store_true")
    return parser.parse_args(argv)


def build_config(args: argparse.Namespace) -> zenoh.Config:
    config = zenoh.Config.from_file(args.config) if args.config else zenoh.Config()
    config.insert_json5("mode", json.dumps("router"))
    if args.listen:
        config.insert_json5("listen/endpoints", json.dumps(args.listen))
    if args.connect:
        config.insert_json5("connect/endpoints", json.dumps(args.connect))
    if args.no_multicast_scouting:
        config.insert_json5("scouting/multicast/enabled", "false")
    return config


def main(argv: list[str]) -> int:
    zenoh.init_log_from_env_or("info")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    args = parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    with zenoh.open(build_config(args)) as session:
        logger.info("router %s up (config %s)", session.zid(), args.config or "default")
        stop.wait()
        logger.info("stopping")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
