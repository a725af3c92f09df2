"""Round trip of a real ~1.5 KB inference request over Zenoh on loopback TCP (two processes).

    .venv/bin/python bench/zenoh_roundtrip.py --calls 2000 --json bench/results/zenoh_roundtrip.json

A responder process declares a queryable that decodes the request and answers with an encoded
reply of n=4 actions (no inference), so the figure is transport + codec only. The query is the
robot's own: `InferenceClient.query` (robot_client/inference_client.py: one `session.get` with the
server's target and consolidation, the reply decoded and classified). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import time

import numpy as np

from protocol import InferenceReply, InferenceRequest, KeySpace, decode, encode
from protocol.session import ZenohConfig, open_session
from server.process import free_port


def _responder(endpoint: str, ready: mp.Event, stop: mp.Event) -> None:
    keys = KeySpace()

    def answer(query) -> None:
        request = decode(query.payload.to_bytes(), InferenceRequest)
        reply = InferenceReply(
            request.robot_id,
            request.seq,
            request.tick,
            np.zeros((4, 12), np.float32),
            "bench",
            "bench-srv",
            0.0,
            0.0,
            1,
        )
        query.reply(query.key_expr, encode(reply))

    with open_session(ZenohConfig(listen=(endpoint,))) as session:
        queryable = session.declare_queryable(keys.infer_all(), answer, complete=True)
        ready.set()
        stop.wait()
        queryable.undeclare()


def _request(seq: int) -> InferenceRequest:
    rng = np.random.default_rng(seq)
    now = time.time()
    return InferenceRequest(
        "bench-0",
        seq,
        seq,
        now,
        now + 0.02,
        rng.standard_normal((8, 30)).astype(np.float32),
        rng.standard_normal((8, 12)).astype(np.float32),
        rng.standard_normal((8, 3)).astype(np.float32),
    )


def _summary(samples_ms: list[float]) -> dict[str, float]:
    arr = np.asarray(samples_ms)
    return {
        "median_ms": float(np.median(arr)),
        "p99_ms": float(np.percentile(arr, 99)),
        "calls": len(arr),
    }


def main(calls: int, json_path: str | None) -> dict:
    from robot_client.inference_client import InferenceClient

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    ready, stop = mp.Event(), mp.Event()
    proc = mp.Process(target=_responder, args=(endpoint, ready, stop), daemon=True)
    proc.start()
    ready.wait(30)
    keys = KeySpace()
    payload_bytes = len(encode(_request(0)))
    results: dict[str, dict[str, float]] = {}
    try:
        with open_session(ZenohConfig(connect=(endpoint,))) as session:
            client = InferenceClient(session, keys, "bench-0")
            client.wait_until_reachable(30.0)  # routes appear a moment after connecting
            samples = []
            for seq in range(calls + 50):
                data = encode(_request(seq))
                start = time.perf_counter()
                answers = client.query(data, timeout=1.0)
                elapsed = (time.perf_counter() - start) * 1e3
                if answers and answers[0].ok and answers[0].reply.seq == seq and seq >= 50:
                    samples.append(elapsed)  # the first 50 are warm-up
            results["InferenceClient.query"] = _summary(samples)
    finally:
        stop.set()
        proc.join(10)
    out = {"payload_bytes": payload_bytes, "cpu_count": os.cpu_count(), "results": results}
    print("| method | request bytes | calls | median ms | p99 ms |\n|---|---|---|---|---|")
    for name, r in results.items():
        print(
            f"| {name} | {payload_bytes} | {r['calls']} | {r['median_ms']:.3f} | {r['p99_ms']:.3f} |"
        )
    if json_path:
        os.makedirs(os.path.dirname(json_path) or ".", exist_ok=True)
        with open(json_path, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    main(args.calls, args.json)
