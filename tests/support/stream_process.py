"""Request streams in their own process, so neither the fuzzer's nor an in-process server's
Python work can starve them (one GIL per process): they measure what separate robots see.

    streams = StreamProcess("tcp/127.0.0.1:7447", "r0,r1", rate_hz=50.0).start()
    ...
    stats = streams.stop()          # one StreamStats dict per robot

    python -m tests.support.stream_process --endpoint tcp/127.0.0.1:7447 --robots r0,r1
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from protocol import KeySpace
from robot_client.request_stream import CONTROL_PERIOD_S, RequestStream, wait_for_server


def _streams_main(argv: list[str] | None = None) -> int:
    """`python -m tests.support.stream_process --endpoint E --robots a,b --rate 50 --history 8`:
    stream until stdin closes (or `--seconds` pass), then print every stream's stats as JSON."""
    import argparse
    import sys

    from protocol.session import ZenohConfig, open_session

    parser = argparse.ArgumentParser()
    parser.add_argument("--endpoint", required=True)
    parser.add_argument("--robots", default="good-0")
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--history", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=0.0)
    parser.add_argument("--deadline-ms", type=float, default=CONTROL_PERIOD_S * 1e3)
    args = parser.parse_args(argv)
    with open_session(ZenohConfig(mode="peer", connect=(args.endpoint,))) as session:
        keys = KeySpace()
        wait_for_server(session, keys, history=args.history)
        streams = [
            RequestStream(
                session,
                keys,
                robot,
                rate_hz=args.rate,
                history=args.history,
                deadline_s=args.deadline_ms / 1e3,
                query_timeout_s=max(1.0, 2 * args.deadline_ms / 1e3),
            )
            for robot in args.robots.split(",")
        ]
        for i, stream in enumerate(streams):
            stream.start()
            time.sleep(1.0 / args.rate / len(streams) * (i > 0))  # spread them over a period
        print("started", flush=True)
        if args.seconds > 0:
            time.sleep(args.seconds)
        else:
            sys.stdin.read()
        stats = [stream.stop().as_dict() for stream in streams]
    print(json.dumps(stats), flush=True)
    return 0


class StreamProcess:
    """`RequestStream`s in a child process, so neither the fuzzer's nor an in-process server's
    Python work can starve them (one GIL per process): they measure what separate robots see."""

    def __init__(
        self,
        endpoint: str,
        robots: str = "good-0",
        rate_hz: float = 50.0,
        history: int = 8,
        deadline_ms: float = CONTROL_PERIOD_S * 1e3,
    ) -> None:
        self.args = [
            "--endpoint", endpoint, "--robots", robots, "--rate", str(rate_hz),
            "--history", str(history), "--deadline-ms", str(deadline_ms),
        ]  # fmt: skip
        self.proc: Any = None

    def start(self, timeout: float = 60.0) -> StreamProcess:
        import subprocess
        import sys

        repo = Path(__file__).resolve().parents[2]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.support.stream_process", *self.args],
            cwd=repo,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + timeout
        line = self.proc.stdout.readline()  # "started" once a server has answered
        if line.strip() != "started" or time.monotonic() > deadline:
            self.proc.kill()
            raise RuntimeError(f"stream process did not start: {line!r}")
        return self

    def stop(self, timeout: float = 30.0) -> list[dict[str, Any]]:
        out, _ = self.proc.communicate("", timeout=timeout)
        return json.loads(out.strip().splitlines()[-1])


if __name__ == "__main__":
    raise SystemExit(_streams_main())
