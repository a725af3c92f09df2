"""Falls when the server dies under a walking robot: the shipped DDPM in real time over Zenoh, the
server SIGKILLed mid-walk and restarted on the same checkpoint directory, N trials per speed.

    .venv/bin/python -m scripts.fault_walk --speeds 0.3,0.5,0.7 --trials 3 \\
        --json results/eval/fault_walk.json

Each trial: a fresh `diffuseloco serve` and robot client, the goal set, `--kill-at` seconds of
walking, SIGKILL, `--down` seconds with no server, a restart (which takes its own seconds to load
and warm up: the robot sees the whole gap), then walking to `--duration`. Reported per trial:
falls and their times, ticks per mode, the longest run of fallback ticks and when it was, whether
the robot was back in POLICY at the end, and the gait it walked before the kill and after it was
back in POLICY. `--reentry-ticks` sets how many ticks SAFE's exit blends its last action into the
plans (the stand hold's blend changed the four-gait policy's restart gait, docs/results.md).
Trial i uses seed `--first-seed` + i and randomized dynamics (sim.randomization, as the eval
suites do).
The tests/reliability fault suite does the same with untrained checkpoints (where falls
mean nothing); this is the figure a robot owner asks for.
"""

from __future__ import annotations

import argparse
import json
import secrets
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from robot_client.modes import SafetyConfig
from robot_client.records import TickRecord
from server.process import ServerProcess, http_json
from sim.evaluation.metrics import classify_gait

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "checkpoints" / "go1_walk.onnx"
SETTLE_TICKS = 75  # 1.5 s of POLICY before a gait is read (restart_probe.py's settle)


def longest_fallback_run(modes: list[str]) -> tuple[int, int] | None:
    """[start, end) of the longest run of ticks outside POLICY after the first POLICY tick (the
    outage; a lone late plan elsewhere is not it), None when there is none."""
    best: tuple[int, int] | None = None
    start = None
    started = False
    for i, mode in enumerate([*modes, "policy"]):
        started = started or mode == "policy"
        if not started:
            continue
        if mode != "policy" and start is None:
            start = i
        elif mode == "policy" and start is not None:
            if best is None or i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    return best


def longest_fallback(modes: list[str]) -> int:
    """Longest run of consecutive ticks outside POLICY, after the first POLICY tick."""
    run = longest_fallback_run(modes)
    return 0 if run is None else run[1] - run[0]


def fall_ticks(records: list[TickRecord]) -> list[int]:
    """Run ticks of the falls: a fall ends its episode (the client resets on a fall, and these runs
    set no episode length), so each is the last tick recorded in an episode that has a successor."""
    return [a.index for a, b in zip(records, records[1:], strict=False) if b.episode != a.episode]


def gaits_around_fallback(
    modes: list[str],
    contacts: np.ndarray,
    run: tuple[int, int] | None,
    settle_ticks: int = SETTLE_TICKS,
) -> tuple[str | None, str | None]:
    """The gait walked before the fallback `run` ([start, end), `longest_fallback_run`'s) and after
    it, each read from `settle_ticks` after POLICY took over (contacts: (T, 4) bool); None where no
    such ticks are."""
    if "policy" not in modes:
        return None, None
    first = modes.index("policy")
    before = contacts[first + settle_ticks : len(modes) if run is None else run[0]]
    after = contacts[run[1] + settle_ticks :] if run is not None else contacts[:0]
    return (
        classify_gait(before) if len(before) else None,
        classify_gait(after) if len(after) else None,
    )


def one_trial(
    checkpoint: Path, vx: float, seed: int, args: argparse.Namespace, work: Path
) -> dict[str, Any]:
    token = secrets.token_hex(8)
    server = ServerProcess.loopback(checkpoint, work, token).start(ready_timeout=120.0)
    meta = server.status["active_checkpoint"]["metadata"]
    height = float(meta["default_goal"]["height"])
    config = RobotClientConfig(
        robot_id="go1-fault",
        zenoh=ZenohConfig(connect=(server.zenoh_listen,)),
        history=int(meta["history"]),
        default_goal=(0.0, 0.0, height),
        startup_wait=30.0,
        reply_timeout=0.5,
        seed=seed,
        randomize=not args.nominal,
        safety=SafetyConfig(
            stand_blend_ticks=args.stand_blend_ticks, reentry_ticks=args.reentry_ticks
        ),
    )
    result: dict[str, Any] = {}
    try:
        with RobotClient(config) as client:
            goal = {"vx": vx, "yaw_rate": 0.0, "height": height}
            code, body = http_json(
                "PUT", f"{server.url}/robots/go1-fault/goal", token=token, body=goal
            )
            if code != 200:
                raise RuntimeError(f"goal refused: {code} {body}")
            runner = threading.Thread(target=lambda: result.update(s=client.run(args.duration)))
            runner.start()
            time.sleep(args.kill_at)
            server.kill()
            time.sleep(args.down)
            restart_began = time.monotonic()
            server.start(ready_timeout=120.0)
            restart_s = time.monotonic() - restart_began
            runner.join(timeout=args.duration + 120.0)
    finally:
        server.stop()
    summary = result["s"]
    modes = [r.mode for r in summary.records]
    contacts = np.array([r.foot_contacts for r in summary.records], dtype=bool).reshape(-1, 4)
    run = longest_fallback_run(modes)
    gait_before, gait_after = gaits_around_fallback(modes, contacts, run)
    return {
        "vx": vx,
        "seed": seed,
        "falls": summary.falls,
        "mode_ticks": summary.mode_ticks,
        "longest_fallback_ticks": longest_fallback(modes),
        "back_in_policy": bool(modes) and modes[-1] == "policy",
        "restart_s": round(restart_s, 2),
        "distance_m": round(summary.distance_m, 2),
        "gait_before": gait_before,
        "gait_after": gait_after,
        # s since the run's first tick; the kill came `kill_at` s of wall time after the goal
        "fall_s": [round(i * config.control_dt, 2) for i in fall_ticks(summary.records)],
        "fallback_s": None if run is None else [round(i * config.control_dt, 2) for i in run],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--checkpoint", type=Path, default=SHIPPED)
    parser.add_argument("--speeds", default="0.3,0.5,0.7", help="goal vx values, m/s")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--duration", type=float, default=14.0, help="s of robot time per trial")
    parser.add_argument("--kill-at", type=float, default=5.0, help="s of walking before SIGKILL")
    parser.add_argument("--down", type=float, default=1.0, help="s before the restart begins")
    parser.add_argument("--first-seed", type=int, default=0, help="seed of each speed's trial 0")
    parser.add_argument(
        "--stand-blend-ticks",
        type=int,
        default=SafetyConfig().stand_blend_ticks,
        help="ticks SAFE takes from the pose it entered in to the stand pose (robot_client.modes)",
    )
    parser.add_argument(
        "--reentry-ticks",
        type=int,
        default=SafetyConfig().reentry_ticks,
        help="ticks SAFE's exit blends its last action into the plans (robot_client.modes)",
    )
    parser.add_argument(
        "--nominal",
        action="store_true",
        help="nominal dynamics (default: randomized per trial by its seed)",
    )
    parser.add_argument("--json", default="results/eval/fault_walk.json")
    args = parser.parse_args(argv)
    trials = []
    for vx in (float(v) for v in args.speeds.split(",") if v):
        for i in range(args.trials):
            with tempfile.TemporaryDirectory(prefix="fault-walk-") as work:
                row = one_trial(args.checkpoint, vx, args.first_seed + i, args, Path(work))
            trials.append(row)
            print(
                f"vx {vx:.1f} seed {row['seed']}: falls {row['falls']}, modes {row['mode_ticks']}, "
                f"longest fallback {row['longest_fallback_ticks']} ticks, restart "
                f"{row['restart_s']} s, back in policy {row['back_in_policy']}, gait "
                f"{row['gait_before']} -> {row['gait_after']}",
                flush=True,
            )
    out = {"config": {k: str(v) for k, v in vars(args).items()}, "trials": trials}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
