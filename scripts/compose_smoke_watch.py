"""Watch one robot's telemetry over Zenoh and judge it against a goal: the measuring half of
scripts/compose_smoke.sh (which sets goals and swaps checkpoints with curl).

    .venv/bin/python -m scripts.compose_smoke_watch --connect tcp/127.0.0.1:7447 --robot-id go1-0 \\
        --goal-vx 0.5 [--expect-checkpoint 704de8b60bd6030f] [--zenoh-config deploy/zenoh/x.json5]

It subscribes to the robot's telemetry key as a Zenoh client, drops the first `--settle` seconds
(the robot is still answering the previous goal), then averages the base-frame vx over `--window`
seconds. Passes (exit 0) when the mean is within `--tolerance` of the goal, the robot never fell,
and, with `--expect-checkpoint`, every sample of the window came from that checkpoint. Prints one
JSON line with what it measured either way; exit 1 on a failed check, 2 when no telemetry came.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any

from protocol.codec import decode
from protocol.errors import ProtocolError
from protocol.keys import KeySpace
from protocol.messages import Telemetry
from protocol.session import ZenohConfig, open_session

logger = logging.getLogger("compose_smoke_watch")


@dataclass(frozen=True)
class Sample:
    """The fields of one telemetry message that the verdict reads."""

    vx: float  # m/s, base frame
    checkpoint_id: str
    fallen: bool
    deadline_misses: int = 0  # cumulative since the robot started
    latency_ms: float = -1.0  # last inference round trip


@dataclass(frozen=True)
class Verdict:
    samples: int
    mean_vx: float
    goal_vx: float
    tolerance: float
    fallen: bool
    checkpoints: list[str]
    ok: bool
    reason: str
    deadline_misses: int = 0  # in the window: the robot's planner had no fresh plan in time
    max_latency_ms: float = -1.0


def judge(
    samples: list[Sample],
    goal_vx: float,
    tolerance: float,
    expect_checkpoint: str | None = None,
    changed_from: float | None = None,
) -> Verdict:
    """Mean vx within `tolerance` of the goal, no fall, (if given) only `expect_checkpoint`, and
    (if given) a mean that moved from `changed_from` by at least half the way to the goal, so that
    a robot ignoring a new goal fails even when both goals are within `tolerance` of each other.

    The mean, not the per-tick value: the base speed swings within every stride."""
    if not samples:
        return Verdict(0, float("nan"), goal_vx, tolerance, False, [], False, "no telemetry")
    mean_vx = sum(s.vx for s in samples) / len(samples)
    fallen = any(s.fallen for s in samples)
    checkpoints = sorted({s.checkpoint_id for s in samples})
    reason = ""
    if fallen:
        reason = "the robot fell"
    elif abs(mean_vx - goal_vx) > tolerance:
        reason = f"mean vx {mean_vx:.3f} m/s is not within {tolerance} of the goal {goal_vx}"
    elif expect_checkpoint is not None and checkpoints != [expect_checkpoint]:
        reason = f"telemetry names checkpoints {checkpoints}, expected only {expect_checkpoint}"
    elif changed_from is not None and abs(mean_vx - changed_from) < abs(goal_vx - changed_from) / 2:
        reason = f"mean vx {mean_vx:.3f} m/s barely moved from {changed_from:.3f} toward {goal_vx}"
    return Verdict(
        len(samples),
        mean_vx,
        goal_vx,
        tolerance,
        fallen,
        checkpoints,
        not reason,
        reason or "ok",
        samples[-1].deadline_misses - samples[0].deadline_misses,
        max(s.latency_ms for s in samples),
    )


def watch(
    config: ZenohConfig, prefix: str, robot_id: str, settle_s: float, window_s: float
) -> list[Sample]:
    """Telemetry samples of `robot_id` that arrive in [settle_s, settle_s + window_s) from now."""
    samples: list[Sample] = []
    lock = threading.Lock()
    start = time.monotonic()

    def on_telemetry(sample: Any) -> None:
        if time.monotonic() - start < settle_s:
            return
        try:
            message = decode(sample.payload.to_bytes(), expect=Telemetry)
        except ProtocolError as exc:
            logger.warning("bad telemetry on %s: %s", sample.key_expr, exc)
            return
        with lock:
            samples.append(
                Sample(
                    float(message.base_lin_vel[0]),
                    message.checkpoint_id,
                    message.fallen,
                    message.deadline_misses,
                    message.latency_ms,
                )
            )

    with open_session(config) as session:
        subscriber = session.declare_subscriber(KeySpace(prefix).telemetry(robot_id), on_telemetry)
        try:
            time.sleep(settle_s + window_s)
        finally:
            subscriber.undeclare()
    with lock:
        return list(samples)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", required=True, help="router endpoint, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--zenoh-config", default=None, help="client JSON5 (credentials, TLS)")
    parser.add_argument("--prefix", default="diffuseloco")
    parser.add_argument("--robot-id", required=True)
    parser.add_argument("--goal-vx", type=float, required=True, help="m/s")
    parser.add_argument("--tolerance", type=float, default=0.15, help="m/s")
    parser.add_argument("--settle", type=float, default=3.0, help="s ignored after the start")
    parser.add_argument("--window", type=float, default=5.0, help="s averaged")
    parser.add_argument("--expect-checkpoint", default=None, help="checkpoint id of every sample")
    parser.add_argument("--changed-from", type=float, default=None, help="previous mean vx, m/s")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)

    config = ZenohConfig.from_strings(
        mode="client", connect=args.connect, config_file=args.zenoh_config
    )
    samples = watch(config, args.prefix, args.robot_id, args.settle, args.window)
    verdict = judge(
        samples, args.goal_vx, args.tolerance, args.expect_checkpoint, args.changed_from
    )
    print(json.dumps(asdict(verdict)))
    if not samples:
        return 2
    return 0 if verdict.ok else 1


if __name__ == "__main__":
    sys.exit(main())
