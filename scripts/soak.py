"""Soak: N simulated robots streaming inference requests at 50 Hz against one `diffuseloco serve`
process for M minutes; samples the server's RSS, counts errors and misses, and checks p99.

    .venv/bin/python -m scripts.soak --minutes 10                   # 16 streams, tiny random ckpt
    .venv/bin/python -m scripts.soak --minutes 3 --streams 16 --checkpoint runs/x/model.onnx \\
        --json runs/soak/soak.json

The load generator is `robot_client/request_stream.py`, the reliability suite's too. Every window
(default 30 s) prints one row: requests, OK replies, error replies by code, misses (no OK reply
within the 20 ms deadline), duplicates, p50/p99/max round trip, server RSS.
The verdict at the end: no error replies outside machine stalls, no duplicates or lost requests,
p99 within the deadline, and RSS growth from the end of the first window to the end under
`--max-growth-mb`; `passed_strict` also asks for no error replies at all. A machine stall is one
that `scripts/stall_probe.py`, run beside the soak under SCHED_FIFO, saw too: a request in flight
during it and answered DEADLINE_EXPIRED was the machine's doing, not the server's.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from protocol import KeySpace
from protocol.session import ZenohConfig, open_session
from robot_client.request_stream import RequestStream, percentiles, run_paced, wait_for_server
from server.process import ServerProcess, free_port

logger = logging.getLogger("soak")
REPO = Path(__file__).resolve().parents[1]
TOKEN = "soak-token-0123456789"


def rss_mb(pid: int) -> float:
    """Resident set size of `pid` in MiB (Linux /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def window_row(streams: list[RequestStream], pid: int, started: float) -> dict[str, Any]:
    """One table row over the queries finished since the last row; times count from `started`."""
    t = time.monotonic() - started
    parts = [s.stats(take_finished=True) for s in streams]
    errors: dict[str, int] = {}
    for p in parts:
        for code, n in p.errors.items():
            errors[code] = errors.get(code, 0) + n
    latencies = [v for p in parts for v in p.latencies]
    slow = [entry for p in parts for entry in p.slow]
    return {
        "t_s": round(t, 1),
        "sent": sum(p.sent for p in parts),
        "ok": sum(p.ok for p in parts),
        "errors": errors,
        "misses": sum(p.misses for p in parts),
        "no_answer": sum(p.no_answer for p in parts),
        "duplicates": sum(p.duplicates for p in parts),
        "mismatched": sum(p.mismatched for p in parts),
        "latency_ms": percentiles(latencies),
        "server_rss_mb": round(rss_mb(pid), 1),
        "slow_ok": slow_breakdown(slow),
        "error_sent_s": sorted(
            round(sent - started, 3) for p in parts for sent, _ in p.error_messages
        ),
        "error_samples": [
            f"t={sent - started:.3f} s {text}"
            for sent, text in sorted(m for p in parts for m in p.error_messages)[:5]
        ],
        "_latencies": latencies,
    }


def slow_breakdown(slow: list[tuple[float, float, float]]) -> dict[str, Any]:
    """Where the time of the slow OK replies went: in the server's queue, in inference, or
    outside the server (network, Zenoh threads and the generator itself); max ms of each."""
    if not slow:
        return {"count": 0}
    outside = [rt - queue - infer for rt, queue, infer in slow]
    return {
        "count": len(slow),
        "max_round_trip_ms": round(max(rt for rt, _, _ in slow), 2),
        "max_queue_ms": round(max(q for _, q, _ in slow), 2),
        "max_infer_ms": round(max(i for _, _, i in slow), 2),
        "max_outside_server_ms": round(max(outside), 2),
    }


def send_round_robin(streams: list[RequestStream], rate_hz: float, halt: threading.Event) -> None:
    """Drive every stream from one thread, their sends spread evenly over each period.

    Sixteen sender threads in one Python process contend for the GIL with the reply callbacks,
    and that contention shows up as latency of the server; real robots are separate processes.
    Runs until `halt` is set.
    """
    turn = itertools.cycle(streams)
    slot = 1.0 / rate_hz / len(streams)
    run_paced(slot, halt, lambda: next(turn).send_one(), max_lag=5.0 / rate_hz)


def start_stall_probes(work: Path) -> dict[str, tuple[Any, Path]]:
    """scripts/stall_probe.py asking for SCHED_FIFO: what it sees late, the machine stalled.
    (One probe only: each wakes 1,000 times a second, which is load on two cores too.)"""
    out = work / "stalls_fifo.json"
    args = [sys.executable, "-m", "scripts.stall_probe", "--out", str(out), "--fifo"]
    return {"fifo": (subprocess.Popen(args, cwd=REPO), out)}


def stop_stall_probes(probes: dict[str, tuple[Any, Path]]) -> dict[str, dict[str, Any]]:
    found = {}
    for name, (proc, out) in probes.items():
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(10)
            found[name] = json.loads(out.read_text())
        except (subprocess.TimeoutExpired, OSError, ValueError) as exc:
            proc.kill()
            logger.warning("stall probe %s gave nothing: %s", name, exc)
    return found


def stall_summary(
    stalls: dict[str, dict[str, Any]],
    rows: list[dict[str, Any]],
    deadline_ms: float,
    origin: float,
) -> dict[str, Any]:
    """Per probe: late wake-ups over 5 and 15 ms, the worst, and how many error replies were
    for requests in flight while that probe was stalled (sent within one deadline before the
    stall began, or during it). `origin`: the soak's start (time.monotonic()), which the rows'
    `error_sent_s` count from."""
    errors_sent = [t for r in rows for t in r["error_sent_s"]]
    out = {}
    for name, found in stalls.items():
        late = found["late"]
        spans = [(due - origin, due - origin + ms / 1e3) for due, ms in late]
        during = sum(
            any(begin - deadline_ms / 1e3 <= t <= end for begin, end in spans) for t in errors_sent
        )
        out[name] = {
            "policy": found["policy"],
            "late_over_5ms": len(late),
            "late_over_15ms": sum(ms > 15 for _, ms in late),
            "worst_ms": max((ms for _, ms in late), default=0.0),
            "error_replies_sampled": len(errors_sent),
            "error_replies_during_a_stall": during,
        }
    return out


def format_table(rows: list[dict[str, Any]]) -> str:
    head = f"{'t (s)':>7} {'sent':>7} {'ok':>7} {'errors':>8} {'misses':>7} {'dup':>4} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'RSS MiB':>8}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lat = r["latency_ms"]
        lines.append(
            f"{r['t_s']:>7.1f} {r['sent']:>7} {r['ok']:>7} {sum(r['errors'].values()):>8} "
            f"{r['misses']:>7} {r['duplicates']:>4} {lat.get('p50', 0):>7.2f} "
            f"{lat.get('p99', 0):>7.2f} {lat.get('max', 0):>7.2f} {r['server_rss_mb']:>8.1f}"
        )
    return "\n".join(lines)


def soak(args: argparse.Namespace) -> dict[str, Any]:
    work = Path(tempfile.mkdtemp(prefix="soak-"))
    ckpt_dir = work / "checkpoints"
    ckpt_dir.mkdir()
    if args.checkpoint:
        shutil.copy(args.checkpoint, ckpt_dir / "soak.onnx")
    else:
        from trainer.export import export_random_checkpoint

        export_random_checkpoint(ckpt_dir / "soak.onnx", config="tiny")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    server = ServerProcess(
        "soak.onnx", ckpt_dir, endpoint, free_port(), token=TOKEN, server_id="srv-soak",
        args=tuple(args.server_arg), log_path=work / "server.log",
    ).start(ready_timeout=120.0)  # fmt: skip
    probes = start_stall_probes(work) if args.stall_probe else {}
    rows: list[dict[str, Any]] = []
    if args.generator_nice:
        # After the server started (it keeps the default niceness): on two cores the generator's
        # threads and the server's compete for CPU, and a robot's own computer would not take
        # CPU from the server. Raising niceness needs no privilege.
        os.nice(args.generator_nice)
    if args.generator_gc == "off":
        # The generator keeps every record of a window alive; a full collection over them pauses
        # all its threads, and that pause would be billed to the server as latency.
        gc.disable()
    try:
        with open_session(ZenohConfig(mode="peer", connect=(endpoint,))) as session:
            keys = KeySpace()
            wait_for_server(session, keys, history=args.history)
            streams = [
                RequestStream(session, keys, f"soak-{i}", rate_hz=args.rate, history=args.history)
                for i in range(args.streams)
            ]
            sender, halt = None, threading.Event()
            if args.sender == "one-thread":
                sender = threading.Thread(
                    target=send_round_robin, args=(streams, args.rate, halt), daemon=True
                )
                sender.start()
            else:
                for i, stream in enumerate(streams):
                    stream.start()
                    time.sleep(1.0 / args.rate / args.streams * (i > 0))
            started = time.monotonic()
            end = started + args.minutes * 60.0
            while time.monotonic() < end:
                time.sleep(min(args.window, max(0.0, end - time.monotonic())))
                rows.append(window_row(streams, server.proc.pid, started))
                print(format_table(rows[-1:]).splitlines()[-1], flush=True)
                if rows[-1]["slow_ok"]["count"] or rows[-1]["error_samples"]:
                    print(f"        slow OK: {rows[-1]['slow_ok']}", flush=True)
                    for message in rows[-1]["error_samples"]:
                        print(f"        {message}", flush=True)
            halt.set()
            if sender is not None:
                sender.join(timeout=5.0)
            for stream in streams:
                stream.stop()
            rows.append(window_row(streams, server.proc.pid, started))  # stragglers
        alive = server.proc.poll() is None
    finally:
        gc.enable()
        stalls = stop_stall_probes(probes)
        server.stop(timeout=20.0)
    all_lat = [v for r in rows for v in r.pop("_latencies")]
    total = {
        k: sum(r[k] for r in rows)
        for k in ("sent", "ok", "misses", "no_answer", "duplicates", "mismatched")
    }
    errors: dict[str, int] = {}
    for r in rows:
        for code, n in r["errors"].items():
            errors[code] = errors.get(code, 0) + n
    rss_after_first = rows[0]["server_rss_mb"] if rows else float("nan")
    rss_end = rows[-1]["server_rss_mb"] if rows else float("nan")
    growth = round(rss_end - rss_after_first, 1)
    p99 = percentiles(all_lat).get("p99", float("inf"))
    deadline_ms = 1e3 / args.rate
    machine_stalls = stall_summary(stalls, rows, deadline_ms, started)
    # An error whose request was in flight while the SCHED_FIFO probe could not run either was
    # the machine's (a paused virtual CPU), not the server's; unsampled errors count as the
    # server's. Without a probe every error is the server's.
    in_stalls = machine_stalls.get("fifo", {}).get("error_replies_during_a_stall", 0)
    checks = {
        "server_alive": alive,
        "no_error_replies_outside_machine_stalls": sum(errors.values()) - in_stalls == 0,
        "nothing_lost_or_twice": total["no_answer"] == 0
        and total["duplicates"] == 0
        and total["mismatched"] == 0,
        "p99_within_deadline": p99 <= deadline_ms,
        "memory_flat": growth <= args.max_growth_mb,
    }
    result = {
        "config": {k: v for k, v in vars(args).items() if k != "json"},
        "offered_per_s": args.streams * args.rate,
        "total": total,
        "errors": errors,
        "latency_ms": percentiles(all_lat),
        "deadline_ms": deadline_ms,
        "server_rss_mb": {"after_first_window": rss_after_first, "end": rss_end, "growth": growth},
        "checks": checks,
        "passed": all(checks.values()),
        "passed_strict": all(checks.values()) and not errors,  # no error replies at all
        "machine_stalls": machine_stalls,
        "windows": rows,
        "server_log": str(server.log_path),
    }
    print()
    print(format_table(rows))
    print(
        f"\n{total['sent']} requests ({args.streams} streams × {args.rate:g} Hz × "
        f"{args.minutes:g} min): ok {total['ok']}, errors {errors or 0}, misses {total['misses']} "
        f"({100 * total['misses'] / max(1, total['sent']):.3f} %), duplicates {total['duplicates']}, "
        f"p99 {p99:.2f} ms (deadline {deadline_ms:.0f} ms), RSS {rss_after_first:.1f} -> "
        f"{rss_end:.1f} MiB ({growth:+.1f})"
    )
    for name, summary in result["machine_stalls"].items():
        print(f"stall probe {name}: {summary}")
    print("checks:", ", ".join(f"{k} {'ok' if v else 'FAILED'}" for k, v in checks.items()))
    print(f"strict (no error replies at all): {'ok' if result['passed_strict'] else 'FAILED'}")
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--streams", type=int, default=16)
    parser.add_argument("--rate", type=float, default=50.0, help="requests per second per stream")
    parser.add_argument("--history", type=int, default=8, help="h of the checkpoint")
    parser.add_argument("--window", type=float, default=30.0, help="seconds per table row")
    parser.add_argument("--checkpoint", help="an .onnx to serve (default: a random tiny one)")
    parser.add_argument("--max-growth-mb", type=float, default=20.0)
    parser.add_argument(
        "--sender",
        choices=("one-thread", "per-stream"),
        default="one-thread",
        help="one thread sends for all streams (default), or one thread per stream",
    )
    parser.add_argument(
        "--generator-gc",
        choices=("off", "on"),
        default="off",
        help="Python's cyclic GC in the load generator process (off by default)",
    )
    parser.add_argument(
        "--generator-nice",
        type=int,
        default=0,
        help="niceness added to the load generator after the server starts (0: same as server)",
    )
    parser.add_argument(
        "--stall-probe",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="run scripts/stall_probe.py (SCHED_FIFO when allowed) beside the soak",
    )
    parser.add_argument("--json", default="runs/soak/soak.json")
    parser.add_argument(
        "--server-arg", action="append", default=[], help="extra `diffuseloco serve` flag (repeat)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=os.environ.get("DIFFUSELOCO_LOG_LEVEL", "WARNING"))
    result = soak(args)
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2))
    print(f"wrote {path}")
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
