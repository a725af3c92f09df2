"""`diffuseloco demo`: the whole product on one machine, no Docker, no arguments.

    diffuseloco demo                      # until Ctrl-C
    diffuseloco demo --duration 30        # bounded, then a summary

Starts the policy server as a child process (`diffuseloco serve`: Zenoh peer listening on
tcp/127.0.0.1:7447, control surface on http://127.0.0.1:8000, a freshly generated bearer token),
waits until it is ready, reads the active checkpoint's metadata (h, default goal, goal ranges) from
`GET /status`, then runs one simulated Go1 in real time in this process, connected to the server by
Zenoh, and sets a first walking goal through the control surface. The server runs in its own process
so that its Python work never competes with the control loop for the GIL.
"""

from __future__ import annotations

import json
import logging
import secrets
import shutil
import sys
import tempfile
import threading
import urllib.error
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator

from protocol import go1
from protocol.keys import validate_id
from protocol.settings import Settings
from server.process import ServerProcess, free_port, http_json, port_free

logger = logging.getLogger(__name__)

DEFAULT_CHECKPOINT = Path("checkpoints") / "go1_walk.onnx"
READY_TIMEOUT_S = 90.0


class DemoConfig(Settings):
    """What `diffuseloco demo` can be told (flags, DIFFUSELOCO_* variables, a config file)."""

    checkpoint: str = Field(
        "",
        description="ONNX checkpoint (default checkpoints/go1_walk.onnx, else the only .onnx "
        "in checkpoints/)",
    )
    duration: float = Field(0.0, ge=0.0, description="s, then print a summary; 0 = until Ctrl-C")
    http_port: int = Field(
        8000, ge=0, le=65535, description="control-surface port; 0 or busy: any free port"
    )
    zenoh_port: int = Field(
        7447, ge=0, le=65535, description="Zenoh listening port; 0 or busy: any free port"
    )
    robot_id: str = Field("go1", description="id of the demo's robot")
    vx: float = Field(0.5, description="first forward-velocity goal, m/s (0: stand)")
    realtime_factor: float = Field(1.0, gt=0.0, description="simulated seconds per wall second")
    seed: int = Field(0, description="episode e uses seed+e")
    rerun: str = Field(
        "",
        description="log the run for the Rerun viewer: FILE.rrd or a rerun+http:// viewer "
        "address (extra: rerun)",
    )

    @field_validator("robot_id")
    @classmethod
    def _valid_robot_id(cls, value: str) -> str:
        return validate_id(value)


def find_checkpoint(requested: str) -> Path:
    """The checkpoint to serve; ValueError saying what to do when there is none."""
    if requested:
        path = Path(requested)
        if not path.is_file():
            raise ValueError(f"`--checkpoint` {requested!r} is not a file.")
        return path.resolve()
    if DEFAULT_CHECKPOINT.is_file():
        return DEFAULT_CHECKPOINT.resolve()
    found = sorted(Path("checkpoints").glob("*.onnx"))
    if len(found) == 1:
        return found[0].resolve()
    raise ValueError(
        f"no checkpoint: expected {DEFAULT_CHECKPOINT} (or pass --checkpoint PATH); "
        f"found {[str(p) for p in found]}. Train and export one with `diffuseloco train` / `export`."
    )


def stage_checkpoints(checkpoint: Path, directory: Path) -> list[str]:
    """Copy every shipped checkpoint (checkpoints/*.onnx) and `checkpoint` into the demo's own
    checkpoint folder, so each can be activated from the control page; returns the names there."""
    sources = {p.name: p for p in sorted(DEFAULT_CHECKPOINT.parent.glob("*.onnx")) if p.is_file()}
    sources.setdefault(checkpoint.name, checkpoint)
    for name, source in sources.items():
        shutil.copyfile(source, directory / name)
    return sorted(sources)


def _first_goal(metadata: dict[str, Any], vx: float) -> dict[str, float]:
    ranges = metadata.get("goal_ranges") or {}
    default = metadata.get("default_goal") or {}
    lo, hi = ranges.get("vx", [vx, vx])
    return {
        "vx": float(min(max(vx, lo), hi)),
        "yaw_rate": 0.0,
        "height": float(default.get("height", go1.HOME_TRUNK_HEIGHT)),
    }


def run_demo(config: DemoConfig) -> int:
    """Run the demo; returns the exit code."""
    from protocol.session import ZenohConfig
    from robot_client.cli import stop_on_signals
    from robot_client.config import RobotClientConfig
    from robot_client.loop import RobotClient

    try:
        checkpoint = find_checkpoint(config.checkpoint)
    except ValueError as exc:
        print(f"diffuseloco demo: {exc}", file=sys.stderr)
        return 2
    http_port = (
        config.http_port if config.http_port and port_free(config.http_port) else free_port()
    )
    if config.http_port and http_port != config.http_port:
        print(f"port {config.http_port} is busy; the control surface uses {http_port}")
    zenoh_port = (
        config.zenoh_port if config.zenoh_port and port_free(config.zenoh_port) else free_port()
    )
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    url = f"http://127.0.0.1:{http_port}"
    token = secrets.token_urlsafe(24)
    stop = stop_on_signals()
    with tempfile.TemporaryDirectory(prefix="diffuseloco-demo-") as ckpt_dir:
        stage_checkpoints(checkpoint, Path(ckpt_dir))
        server = ServerProcess.loopback(checkpoint, ckpt_dir, token, http_port, zenoh_port)
        try:
            print(f"starting the server with {checkpoint.name} ...", flush=True)
            status = server.start(ready_timeout=READY_TIMEOUT_S).status
            active = status.get("active_checkpoint") or {}
            metadata = active.get("metadata") or {}
            default = metadata.get("default_goal") or {}
            robot_config = RobotClientConfig(
                robot_id=config.robot_id,
                zenoh=ZenohConfig(mode="peer", connect=(endpoint,)),
                history=int(metadata.get("history", 8)),
                default_goal=(0.0, 0.0, float(default.get("height", go1.HOME_TRUNK_HEIGHT))),
                realtime_factor=config.realtime_factor,
                seed=config.seed,
                keep_records=False,
                rerun=config.rerun,
            )
            goal = _first_goal(metadata, config.vx)
            _print_banner(url, token, config.robot_id, active, goal, metadata)
            with RobotClient(robot_config, stop=stop) as client:
                threading.Thread(
                    target=_send_first_goal,
                    args=(url, token, config.robot_id, goal, stop),
                    daemon=True,
                ).start()
                summary = client.run(duration=config.duration or None, stop=stop)
            print("\n" + summary.format(), flush=True)
        except RuntimeError as exc:
            print(f"diffuseloco demo: {exc}", file=sys.stderr)
            return 1
        finally:
            server.stop()
    return 0


def _send_first_goal(
    url: str, token: str, robot_id: str, goal: dict[str, float], stop: threading.Event
) -> None:
    if stop.wait(1.0) or goal["vx"] == 0.0:
        return  # stand for a second first, so the start is visible in telemetry
    try:
        code, body = http_json("PUT", f"{url}/robots/{robot_id}/goal", token, goal)
    except (urllib.error.URLError, ConnectionError, TimeoutError) as exc:
        logger.warning("could not set the first goal: %s", exc)
        return
    if code != 200:
        logger.warning("first goal refused (%d): %s", code, body)


def _print_banner(
    url: str,
    token: str,
    robot_id: str,
    active: dict[str, Any],
    goal: dict[str, float],
    metadata: dict[str, Any],
) -> None:
    ranges = metadata.get("goal_ranges", {})
    lines = [
        "",
        f"  control surface  {url}   (OpenAPI: {url}/docs)",
        f"  API token        {token}",
        f"  checkpoint       {active.get('name', '?')} ({active.get('checkpoint_id', '?')})",
        f"  goal ranges      {json.dumps(ranges)}",
        f"  robot            {robot_id}, walking at vx {goal['vx']:.2f} m/s in 1 s",
        "",
        "  try:",
        f"    curl -X PUT {url}/robots/{robot_id}/goal -H 'Authorization: Bearer {token}' \\",
        "         -H 'Content-Type: application/json' "
        f'-d \'{{"vx": 0.3, "yaw_rate": 0.3, "height": {goal["height"]:.2f}}}\'',
        f"    curl {url}/status",
        "",
        "  Ctrl-C stops everything.",
        "",
    ]
    print("\n".join(lines), flush=True)
