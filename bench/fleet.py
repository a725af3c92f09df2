"""Robots served at 50 Hz by ONE server process over Zenoh on loopback, as a function of fleet size.

    .venv/bin/python bench/fleet.py --json bench/results/fleet.json
    .venv/bin/python bench/fleet.py --fleet 1,4 --duration 2 --configs batch32   # quick

The server is `diffuseloco serve --insecure-local` in its own process (its GIL is its own) on the
shipped checkpoint (`--checkpoint`, default checkpoints/go1_walk.onnx, else the shipped run
exported to a temporary file with the current exporter). A client process simulates N robots:
one thread sends each robot's `InferenceRequest` (h=8 histories, ~1.5 KB, encoded before the run)
every 20 ms (phases staggered evenly) with a 20 ms deadline, as a non-blocking query of the robot's
`InferenceClient` (the robot loop's own path); each reply is classified in its Zenoh callback.
Per request: the round trip (send -> reply), and a deadline miss when no
valid reply arrived within 20 ms (late, error reply such as OVERLOADED / DEADLINE_EXPIRED, or
none). Server configurations: batching on (max_batch 32 and 64, max_wait 1 ms) and off
(max_batch 1); one inference worker unless the configuration says otherwise. Both processes share
this machine's cores, so the client's own load counts against the server (reported as client_cpu).

Headline: the largest fleet whose p99 round trip is below 20 ms with under 1 % deadline misses.
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench._common import (
    finish_machine_info,
    machine_info,
    markdown_table,
    write_json,
)
from server.process import ServerProcess, free_port

logger = logging.getLogger("bench.fleet")
RATE_HZ = 50.0
DEADLINE_S = 0.020
QUERY_TIMEOUT_S = 0.25  # late replies still arrive (and count as misses) up to this
CONFIGS: dict[str, dict[str, float]] = {
    "batch32": {"max_batch": 32, "max_wait_ms": 1.0, "workers": 1},
    "batch64": {"max_batch": 64, "max_wait_ms": 1.0, "workers": 1},
    "batch32-2workers": {"max_batch": 32, "max_wait_ms": 1.0, "workers": 2},
    "no-batching": {"max_batch": 1, "max_wait_ms": 0.0, "workers": 1},
}
PREFIX = "benchfleet"


def shipped_checkpoint(path: str | None, workdir: Path) -> Path:
    if path:
        return Path(path)
    default = Path("checkpoints/go1_walk.onnx")
    if default.is_file():
        return default
    from trainer.export import export_run

    for run in ("runs/go1_walk", "runs/smoke-small"):
        if (Path(run) / "last.pt").is_file():
            return export_run(run, workdir / "go1_walk.onnx")
    raise FileNotFoundError("no checkpoint: pass --checkpoint")


def start_server(
    checkpoint: Path, config: dict[str, float], workdir: Path, extra: tuple[str, ...] = ()
) -> ServerProcess:
    """The server under one batching config; not waited for here: `drive` waits over Zenoh."""
    args = (
        "--insecure-local",
        "--zenoh-prefix", PREFIX,
        "--max-batch", str(int(config["max_batch"])),
        "--max-wait-ms", str(config["max_wait_ms"]),
        "--workers", str(int(config["workers"])),
        "--queue-size", "512",
        *extra,
    )  # fmt: skip
    server = ServerProcess(
        checkpoint.resolve(),
        workdir / "ckpts",
        f"tcp/127.0.0.1:{free_port()}",
        0,
        args=args,
        log_path=workdir / "server.log",
    )
    return server.start(ready_timeout=None)


def make_requests(robots: int, history: int, seed: int = 0) -> list[tuple]:
    """Per robot: fixed (states, actions, goals) arrays; only seq/tick/times change per send."""
    rng = np.random.default_rng(seed)
    home = np.tile([0.0, 0.9, -1.8], 4).astype(np.float32)
    out = []
    for _ in range(robots):
        states = rng.normal(0, 0.1, (history, 30)).astype(np.float32)
        states[:, :12] += home
        states[:, 26] = -1.0  # projected gravity z of a level base
        actions = (home + rng.normal(0, 0.05, (history, 12))).astype(np.float32)
        goals = np.tile(np.array([0.4, 0.0, 0.27], np.float32), (history, 1))
        out.append((states, actions, goals))
    return out


class Tally:
    """Send times (time.monotonic()) and classified answers per (robot, seq)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.sent: dict[tuple[int, int], float] = {}
        self.replies: list[tuple[tuple[int, int], Any]] = []  # (robot, seq), InferenceResult

    def reply(self, key: tuple[int, int], result: Any) -> None:
        with self.lock:
            self.replies.append((key, result))

    def summary(self) -> dict:
        rtt, ok, errors, batch, infer = [], set(), {}, [], []
        for key, result in self.replies:
            sent = self.sent.get(key)
            if sent is None:
                continue
            if result.reply is not None:
                elapsed = result.received_at - sent
                rtt.append(elapsed * 1e3)
                if elapsed <= DEADLINE_S:
                    ok.add(key)
                batch.append(result.reply.batch_size)
                infer.append(result.reply.infer_ms)
            else:
                errors[result.code] = errors.get(result.code, 0) + 1
        arr = np.asarray(rtt)
        sent = len(self.sent)
        return {
            "requests": sent,
            "replies": int(arr.size),
            "p50_ms": float(np.median(arr)) if arr.size else None,
            "p99_ms": float(np.percentile(arr, 99)) if arr.size else None,
            "max_ms": float(arr.max()) if arr.size else None,
            "miss_rate": (sent - len(ok)) / sent if sent else None,
            "errors": errors,
            "mean_batch": float(np.mean(batch)) if batch else None,
            "mean_infer_ms": float(np.mean(infer)) if infer else None,
        }


def drive(endpoint: str, robots: int, duration: float, warmup: float, history: int) -> dict:
    """Run `robots` simulated 50 Hz request streams against the server; return the statistics.

    Every request is encoded before the run (its deadline is its planned send time + 20 ms, as
    a robot's tick clock would set it), so the client's CPU goes to sending, not to msgpack.
    """
    from protocol import InferenceRequest, KeySpace
    from protocol.codec import encode
    from protocol.session import ZenohConfig, open_session
    from robot_client.inference_client import InferenceClient
    from robot_client.request_stream import wait_for_server

    keys = KeySpace(PREFIX)
    data = make_requests(robots, history)
    tally = Tally()
    period = 1.0 / RATE_HZ
    per_robot = int((warmup + duration) * RATE_HZ)
    plan = sorted(
        (period * (k + r / robots), r, k + 1) for r in range(robots) for k in range(per_robot)
    )
    with open_session(ZenohConfig(mode="peer", connect=(endpoint,))) as session:
        wait_for_server(session, keys, history, timeout=60.0, robot_id="bench-ready")
        clients = [InferenceClient(session, keys, f"bench-{r}") for r in range(robots)]
        lead = 0.2 + 20e-6 * len(plan)  # time to encode everything below
        start = time.perf_counter() + lead
        wall0 = time.time() + lead
        payloads = [
            encode(
                InferenceRequest(
                    f"bench-{r}", seq, seq, wall0 + when, wall0 + when + DEADLINE_S, *data[r]
                )
            )
            for when, r, seq in plan
        ]
        t_rec = start + warmup
        cpu0 = os.times()
        for (when, r, seq), payload in zip(plan, payloads, strict=True):
            due = start + when
            delay = due - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            key = (r, seq)
            if due >= t_rec:
                with tally.lock:
                    tally.sent[key] = time.monotonic()
            clients[r].send(
                payload, QUERY_TIMEOUT_S, lambda result, key=key: tally.reply(key, result)
            )
        time.sleep(QUERY_TIMEOUT_S + 0.05)  # let the last replies (and timeouts) arrive
        cpu1 = os.times()
    client_cpu = (cpu1.user + cpu1.system - cpu0.user - cpu0.system) / (
        duration + warmup + QUERY_TIMEOUT_S
    )
    with tally.lock:
        return {"robots": robots, **tally.summary(), "client_cpu": client_cpu}


def headline(rows: list[dict]) -> dict[str, int]:
    """Per configuration, the largest fleet with p99 < 20 ms and < 1 % misses."""
    best: dict[str, int] = {}
    for row in rows:
        ok = row["p99_ms"] is not None and row["p99_ms"] < 20.0 and (row["miss_rate"] or 0) < 0.01
        if ok:
            best[row["config"]] = max(best.get(row["config"], 0), row["robots"])
        else:
            best.setdefault(row["config"], 0)
    return best


COLUMNS = [
    ("config", "server", "s"),
    ("robots", "robots", "d"),
    ("requests", "requests", "d"),
    ("p50_ms", "p50 ms", ".2f"),
    ("p99_ms", "p99 ms", ".2f"),
    ("miss_rate", "deadline misses", ".2%"),
    ("mean_batch", "mean batch", ".1f"),
    ("mean_infer_ms", "ORT ms/batch", ".2f"),
    ("client_cpu", "client CPU (cores)", ".2f"),
]


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fleet", default="1,4,8,16,24,32,48,64", help="fleet sizes")
    parser.add_argument("--configs", default=",".join(CONFIGS), help=f"of {list(CONFIGS)}")
    parser.add_argument("--duration", type=float, default=5.0, help="s recorded per point")
    parser.add_argument("--warmup", type=float, default=1.0, help="s sent before recording")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--json", default=None)
    parser.add_argument(
        "--server-arg",
        action="append",
        default=[],
        help="extra `diffuseloco serve` flag, e.g. --server-arg=--realtime-priority=40 (repeat)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    machine = machine_info()
    sizes = [int(x) for x in args.fleet.split(",") if x]
    rows = []
    with tempfile.TemporaryDirectory(prefix="dl-fleet-") as tmp:
        workdir = Path(tmp)
        checkpoint = shipped_checkpoint(args.checkpoint, workdir)
        from server.metadata import read_metadata_props

        props = read_metadata_props(checkpoint.read_bytes())
        meta = __import__("json").loads(props.get("diffuseloco", "{}"))
        history = int(meta.get("history", 8))
        for name in [c for c in args.configs.split(",") if c]:
            server = start_server(checkpoint, CONFIGS[name], workdir, tuple(args.server_arg))
            try:
                for robots in sizes:
                    row = drive(server.zenoh_listen, robots, args.duration, args.warmup, history)
                    row = {"config": name, **CONFIGS[name], **row}
                    rows.append(row)
                    print(
                        f"{name:18s} robots {robots:3d}: p50 {row['p50_ms'] or 0:.2f} ms "
                        f"p99 {row['p99_ms'] or 0:.2f} ms misses {row['miss_rate'] or 0:.2%}",
                        flush=True,
                    )
            finally:
                server.stop(timeout=10.0)
        out = {
            "checkpoint": str(checkpoint),
            "checkpoint_graph": meta.get("inference_graph", "traced"),
            "server_args": args.server_arg,
            "rate_hz": RATE_HZ,
            "deadline_ms": DEADLINE_S * 1e3,
            "results": rows,
            "headline": headline(rows),
        }
    print("\n" + markdown_table(rows, COLUMNS))
    best = max(out["headline"].items(), key=lambda kv: kv[1], default=("none", 0))
    print(
        f"\nHeadline: one server process holds {best[1]} robots at 50 Hz with p99 < 20 ms "
        f"and < 1 % deadline misses ({best[0]}); per configuration: {out['headline']}"
    )
    out["machine"] = finish_machine_info(machine)
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
