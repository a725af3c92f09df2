"""End-to-end loop figures: simulator speed, collection throughput, Zenoh overhead over inference.

    .venv/bin/python bench/loop.py --json bench/results/loop.json
    .venv/bin/python bench/loop.py --ticks 500 --transitions 500 --calls 100   # quick

1. Simulator real-time factor: `sim.env.Go1Env` stepped at 50 Hz (10 PD substeps per tick) with
   the fixed stand action; real-time factor = simulated seconds / wall seconds, one thread.
2. Collection: `sim.collect.generate_shard` (experts on randomized dynamics, one process) in
   transitions/s; `diffuseloco collect --workers 2` runs one such process per core.
3. Zenoh overhead: the same batch-1 request answered by an in-process `InferenceEngine.infer`
   (decode and noise excluded) and over Zenoh by a `diffuseloco serve` process (max_batch 1)
   on loopback (encode + get + server decode/validate/infer/encode + reply decode); the
   difference of the medians is what the wire and the service add to each control step.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bench._common import (
    finish_machine_info,
    machine_info,
    single_thread_env,
    summarize_ms,
    write_json,
)

single_thread_env()


def sim_speed(ticks: int) -> dict:
    from protocol.spaces import CONTROL_DT
    from sim.env import STAND_ACTION, EnvConfig, Go1Env

    env = Go1Env(EnvConfig())
    env.reset(seed=0)
    for _ in range(20):
        env.step(STAND_ACTION)
    t0 = time.perf_counter()
    for _ in range(ticks):
        env.step(STAND_ACTION)
    wall = time.perf_counter() - t0
    return {
        "ticks": ticks,
        "ticks_per_s": ticks / wall,
        "real_time_factor": ticks * CONTROL_DT / wall,
        "substeps_per_tick": env.config.substeps,
    }


def collection_speed(transitions: int) -> dict:
    from sim.collect import CollectConfig, generate_shard

    cfg = CollectConfig(out="unused", transitions=transitions, workers=1, seed=0)
    t0 = time.perf_counter()
    shard = generate_shard(cfg, 0, transitions)
    wall = time.perf_counter() - t0
    done = sum(s["transitions"] for s in shard["stats"].values()) + shard["dropped"]
    return {"transitions": done, "transitions_per_s": done / wall, "processes": 1}


def zenoh_overhead(checkpoint: Path, calls: int, workdir: Path) -> dict:
    from bench.fleet import CONFIGS, PREFIX, make_requests, start_server
    from protocol import InferenceRequest, KeySpace
    from protocol.session import ZenohConfig, open_session
    from robot_client.inference_client import InferenceClient
    from robot_client.request_stream import wait_for_server
    from server.engine import EngineConfig, InferenceEngine, NoiseSource

    engine = InferenceEngine.from_path(checkpoint, EngineConfig())
    states, actions, goals = make_requests(1, engine.history)[0]
    noise = NoiseSource(0)
    local = []
    for i in range(calls + 20):
        z = noise.draw("bench-0", i, engine.noise_shape)
        t0 = time.perf_counter()
        engine.infer(states[None], actions[None], goals[None], z[None])
        if i >= 20:
            local.append(time.perf_counter() - t0)
    server = start_server(checkpoint, CONFIGS["no-batching"], workdir)
    remote, server_infer = [], []
    try:
        keys = KeySpace(PREFIX)
        with open_session(ZenohConfig(mode="peer", connect=(server.zenoh_listen,))) as session:
            wait_for_server(session, keys, engine.history, timeout=60.0, robot_id="bench-ready")
            client = InferenceClient(session, keys, "bench-0")
            for seq in range(1, calls + 21):
                now = time.time()
                req = InferenceRequest("bench-0", seq, seq, now, now + 1.0, states, actions, goals)
                t0 = time.perf_counter()
                (result,) = client.query(req, timeout=1.0)
                elapsed = time.perf_counter() - t0
                reply = result.reply
                if seq > 20 and reply is not None and reply.seq == seq:
                    remote.append(elapsed)
                    server_infer.append(reply.infer_ms / 1e3)
    finally:
        server.stop(timeout=10.0)
    loc, rem, srv = summarize_ms(local), summarize_ms(remote), summarize_ms(server_infer)
    return {
        "checkpoint": str(checkpoint),
        "in_process": loc,
        "over_zenoh": rem,
        "server_infer": srv,
        "overhead_median_ms": rem["median_ms"] - loc["median_ms"],
        "overhead_p99_ms": rem["p99_ms"] - loc["p99_ms"],
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=3000, help="simulated 50 Hz ticks")
    parser.add_argument("--transitions", type=int, default=3000, help="collected transitions")
    parser.add_argument("--calls", type=int, default=500, help="round trips (and local calls)")
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    from bench.fleet import shipped_checkpoint

    machine = machine_info()
    out: dict = {"sim": sim_speed(args.ticks)}
    print(
        f"simulator: {out['sim']['ticks_per_s']:.0f} ticks/s = "
        f"{out['sim']['real_time_factor']:.1f}× real time (one thread)"
    )
    out["collection"] = collection_speed(args.transitions)
    print(f"collection: {out['collection']['transitions_per_s']:.0f} transitions/s per process")
    with tempfile.TemporaryDirectory(prefix="dl-loop-") as tmp:
        checkpoint = shipped_checkpoint(args.checkpoint, Path(tmp))
        z = zenoh_overhead(checkpoint, args.calls, Path(tmp))
    out["zenoh"] = z
    print(
        "| path | median ms | p99 ms |\n|---|---|---|\n"
        f"| in-process engine.infer | {z['in_process']['median_ms']:.3f} | "
        f"{z['in_process']['p99_ms']:.3f} |\n"
        f"| over Zenoh (serve, max_batch 1) | {z['over_zenoh']['median_ms']:.3f} | "
        f"{z['over_zenoh']['p99_ms']:.3f} |\n"
        f"| server-side infer (from replies) | {z['server_infer']['median_ms']:.3f} | "
        f"{z['server_infer']['p99_ms']:.3f} |\n"
        f"\nZenoh + service overhead beyond inference: {z['overhead_median_ms']:.3f} ms median, "
        f"{z['overhead_p99_ms']:.3f} ms at p99."
    )
    out["machine"] = finish_machine_info(machine)
    write_json(args.json, out)
    return out


if __name__ == "__main__":
    main()
