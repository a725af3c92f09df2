"""Inference latency while unauthenticated clients hold `/events` streams open (issue 18).

Starts the server in this process on loopback with a checkpoint, opens `--streams` raw
`GET /events` connections (reading nothing after their first bytes, as an attacker would), and
meanwhile sends one robot's inference requests at 50 Hz for `--duration` s, one at a time,
measuring each round trip. Telemetry from 8 robots at 50 Hz keeps events flowing to every stream.

    .venv/bin/python bench/sse_flood.py --streams 0,500 --duration 10 --json bench/results/sse_flood.json
"""

from __future__ import annotations

import argparse
import json
import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from protocol import InferenceRequest, KeySpace, encode
from protocol.messages import Telemetry
from protocol.session import ZenohConfig, open_session
from server.config import ServerSettings
from server.process import free_port
from server.runner import start_server

KEYS = KeySpace()


def _open_streams(host: str, port: int, count: int) -> tuple[list[socket.socket], int]:
    """`count` GET /events connections; returns the sockets and how many got 200."""
    socks, accepted = [], 0
    for _ in range(count):
        sock = socket.create_connection((host, port), timeout=5)
        sock.sendall(f"GET /events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
        try:
            head = sock.recv(64)
        except TimeoutError:
            head = b""
        accepted += head.startswith(b"HTTP/1.1 200")
        socks.append(sock)
    return socks, accepted


def _telemetry(session, stop: threading.Event) -> None:  # type: ignore[no-untyped-def]
    tokens = [session.liveliness().declare_token(KEYS.robot_alive(f"t{i}")) for i in range(8)]
    tick = 0
    while not stop.is_set():
        for i in range(8):
            t = Telemetry(
                f"t{i}", tick, time.time(), np.zeros(3, np.float32), np.zeros(3, np.float32),
                np.zeros(3, np.float32), [True] * 4, "policy", 5.0, 0,
            )  # fmt: skip
            session.put(KEYS.telemetry(f"t{i}"), encode(t))
        tick += 1
        stop.wait(0.02)
    for token in tokens:
        token.undeclare()


def _latencies(session, history: int, duration: float) -> tuple[list[float], int]:  # type: ignore[no-untyped-def]
    """Round trips (ms) of the requests answered OK, and how many were not (error or timeout):
    a flood that makes requests fail must not read as a faster, smaller sample."""
    from robot_client.inference_client import InferenceClient

    client = InferenceClient(session, KEYS, "bench")
    rng = np.random.default_rng(0)
    out, failed, seq = [], 0, 0
    end = time.monotonic() + duration
    while time.monotonic() < end:
        seq += 1
        now = time.time()
        req = InferenceRequest(
            "bench", seq, seq, now, now + 1.0,
            rng.normal(0, 0.1, (history, 30)).astype(np.float32),
            np.zeros((history, 12), np.float32),
            np.tile(np.array([0.3, 0.0, 0.27], np.float32), (history, 1)),
        )  # fmt: skip
        t0 = time.perf_counter()
        if any(result.ok for result in client.query(req, timeout=1.0)):
            out.append((time.perf_counter() - t0) * 1e3)
        else:
            failed += 1
        time.sleep(max(0.0, 0.02 - (time.perf_counter() - t0)))
    return out, failed


def run(checkpoint: Path, streams: int, duration: float) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with tempfile.TemporaryDirectory() as tmp:
        settings = ServerSettings(
            checkpoint=str(checkpoint), checkpoint_dir=Path(tmp), http_port=0,
            zenoh_listen=endpoint, insecure_local=True, server_id="bench",
        )  # fmt: skip
        with (
            start_server(settings) as live,
            open_session(ZenohConfig(connect=(endpoint,))) as session,
        ):
            history = live.context.registry.active.engine.history
            socks, accepted = _open_streams(live.host, live.port, streams)
            stop = threading.Event()
            pump = threading.Thread(target=_telemetry, args=(session, stop), daemon=True)
            pump.start()
            _latencies(session, history, 1.0)  # warm-up: routes, first batches
            lat, failed = _latencies(session, history, duration)
            stop.set()
            pump.join(5)
            for sock in socks:
                sock.close()
    return {
        "streams_opened": streams,
        "streams_accepted": accepted,
        "requests": len(lat) + failed,
        "failed": failed,  # not answered OK within 1 s: left out of the percentiles below
        "p50_ms": float(np.percentile(lat, 50)) if lat else float("nan"),
        "p95_ms": float(np.percentile(lat, 95)) if lat else float("nan"),
        "p99_ms": float(np.percentile(lat, 99)) if lat else float("nan"),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=Path("checkpoints/go1_walk.onnx"))
    parser.add_argument("--streams", default="0,500", help="comma-separated stream counts")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--json", default="")
    args = parser.parse_args()
    rows = []
    for count in [int(s) for s in args.streams.split(",")]:
        row = run(args.checkpoint.resolve(), count, args.duration)
        print(json.dumps(row), flush=True)
        rows.append(row)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
