"""Machine stall probe: sleeps 1 ms in a loop and records every wake-up that came late.

    .venv/bin/python -m scripts.stall_probe --out runs/soak/stalls.json [--fifo]

Run beside a latency measurement (the soak starts one) to tell the system under test from the
machine: a stall that this almost idle process also saw was not the server's doing. With `--fifo`
it asks for SCHED_FIFO (root or CAP_SYS_NICE; otherwise it says so and runs normally), so CPU
contention inside the machine cannot delay it and what it still sees is the machine itself (a
virtual CPU not running, interrupts). Runs until SIGTERM or SIGINT, then writes the late wake-ups
as `[monotonic s, ms late]` pairs; time.monotonic() is one clock for all processes of a host.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import time
from pathlib import Path

PERIOD_S = 0.001


def request_fifo() -> str:
    """The scheduling policy this process ends up with."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
    except (PermissionError, OSError):
        return "other (SCHED_FIFO refused)"
    return "fifo"


def probe(threshold_ms: float, stop: list[bool]) -> list[list[float]]:
    late: list[list[float]] = []
    while not stop[0]:
        due = time.monotonic() + PERIOD_S
        time.sleep(PERIOD_S)
        woke = time.monotonic()
        late_ms = (woke - due) * 1e3
        if late_ms > threshold_ms:
            late.append([round(due, 4), round(late_ms, 2)])
    return late


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--threshold-ms", type=float, default=5.0)
    parser.add_argument("--fifo", action="store_true", help="ask for SCHED_FIFO priority 50")
    args = parser.parse_args(argv)
    policy = request_fifo() if args.fifo else "other"
    stop = [False]

    def halt(*_: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGTERM, halt)
    signal.signal(signal.SIGINT, halt)
    started = time.monotonic()
    late = probe(args.threshold_ms, stop)
    result = {
        "policy": policy,
        "threshold_ms": args.threshold_ms,
        "started": started,
        "ended": time.monotonic(),
        "late": late,
    }
    Path(args.out).write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
