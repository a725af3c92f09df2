"""What the server knows about the fleet: robots seen (telemetry, inference traffic), goals sent,
and a small thread-safe event bus feeding the `/events` server-sent-event stream.

Zenoh callbacks and worker threads write here; HTTP handlers read. Everything is bounded: robot
entries are capped, each event subscriber has a fixed-size deque (the oldest events drop), and
telemetry events are throttled per robot.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocol.messages import Goal, Telemetry

MAX_ROBOTS = 1024
EVENT_BUFFER = 256
TELEMETRY_EVENT_PERIOD_S = 0.05  # at most 20 telemetry events per robot per second on /events


def telemetry_dict(t: Telemetry) -> dict[str, Any]:
    """JSON form of a telemetry sample (arrays as lists)."""
    return {
        "robot_id": t.robot_id,
        "tick": t.tick,
        "time": t.time,
        "base_lin_vel": [float(v) for v in np.asarray(t.base_lin_vel)],
        "base_ang_vel": [float(v) for v in np.asarray(t.base_ang_vel)],
        "goal": [float(v) for v in np.asarray(t.goal)],
        "contacts": list(t.contacts),
        "mode": t.mode,
        "latency_ms": t.latency_ms,
        "deadline_misses": t.deadline_misses,
        "mode_changes": dict(t.mode_changes),
        "checkpoint_id": t.checkpoint_id,
        "fallen": t.fallen,
        "base_pos": [float(v) for v in np.asarray(t.base_pos)],
        "base_quat": [float(v) for v in np.asarray(t.base_quat)],
        "joint_pos": [float(v) for v in np.asarray(t.joint_pos)],
        "gait": t.gait,
    }


def goal_dict(g: Goal) -> dict[str, Any]:
    return {
        "robot_id": g.robot_id,
        "vx": g.vx,
        "yaw_rate": g.yaw_rate,
        "height": g.height,
        "seq": g.seq,
        "issued_at": g.issued_at,
    }


@dataclass
class RobotRecord:
    robot_id: str
    telemetry: dict[str, Any] | None = None
    telemetry_at: float | None = None  # s, server clock
    telemetry_count: int = 0
    requests: int = 0
    last_request_at: float | None = None
    last_infer_ms: float | None = None
    last_queue_ms: float | None = None
    goal: dict[str, Any] | None = None
    _last_event_at: float = field(default=0.0, repr=False)

    def as_dict(self, now: float) -> dict[str, Any]:
        return {
            "robot_id": self.robot_id,
            "telemetry": self.telemetry,
            "telemetry_age_s": None if self.telemetry_at is None else now - self.telemetry_at,
            "telemetry_count": self.telemetry_count,
            "latency_ms": None if self.telemetry is None else self.telemetry["latency_ms"],
            "requests": self.requests,
            "last_request_age_s": None
            if self.last_request_at is None
            else now - self.last_request_at,
            "last_infer_ms": self.last_infer_ms,
            "last_queue_ms": self.last_queue_ms,
            "goal": self.goal,
        }


class EventSubscription:
    """One `/events` client: a bounded deque drained by the HTTP side."""

    def __init__(self, maxlen: int = EVENT_BUFFER) -> None:
        self._events: collections.deque[tuple[str, dict[str, Any]]] = collections.deque(
            maxlen=maxlen
        )
        self._lock = threading.Lock()

    def push(self, kind: str, data: dict[str, Any]) -> None:
        with self._lock:
            self._events.append((kind, data))

    def drain(self) -> list[tuple[str, dict[str, Any]]]:
        with self._lock:
            events = list(self._events)
            self._events.clear()
        return events


logger = logging.getLogger(__name__)


class Fleet:
    """Robots seen, goals sent, and the event fan-out.

    With `goals_path`, the last goal per robot is written there (atomically) on every change and
    read back at start-up, so a restarted server still knows the goals it set and continues their
    sequence numbers. A failed write is logged and the goal still goes out: robots come first.
    """

    def __init__(self, goals_path: Path | None = None) -> None:
        self._lock = threading.Lock()
        self._robots: dict[str, RobotRecord] = {}
        self._subscribers: set[EventSubscription] = set()
        self._goals_path = goals_path
        if goals_path is not None:
            self._load_goals(goals_path)

    def _load_goals(self, path: Path) -> None:
        try:
            saved = json.loads(path.read_text())
        except FileNotFoundError:
            return
        except (OSError, ValueError) as exc:
            logger.warning("ignoring unreadable goals file %s: %s", path, exc)
            return
        if not isinstance(saved, dict):
            logger.warning("ignoring goals file %s: not a JSON object", path)
            return
        for robot_id, goal in list(saved.items())[:MAX_ROBOTS]:
            if isinstance(goal, dict) and {"vx", "yaw_rate", "height", "seq"} <= set(goal):
                rec = self._record(str(robot_id))
                if rec is not None:
                    rec.goal = goal

    def _save_goals(self) -> None:
        """Atomic write of every robot's last goal (temp file, fsync, rename). Lock held."""
        path = self._goals_path
        if path is None:
            return
        goals = {rid: rec.goal for rid, rec in self._robots.items() if rec.goal is not None}
        try:
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".goals-", suffix=".part")
            try:
                with os.fdopen(fd, "w") as fh:
                    json.dump(goals, fh)
                    fh.flush()
                    os.fsync(fh.fileno())
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError as exc:
            logger.warning("could not persist goals to %s: %s", path, exc)

    def _record(self, robot_id: str) -> RobotRecord | None:
        rec = self._robots.get(robot_id)
        if rec is None:
            if len(self._robots) >= MAX_ROBOTS:
                return None
            rec = self._robots[robot_id] = RobotRecord(robot_id)
        return rec

    # Writers --------------------------------------------------------------------------------

    def note_telemetry(self, telemetry: Telemetry) -> None:
        now = time.time()
        data = telemetry_dict(telemetry)
        with self._lock:
            rec = self._record(telemetry.robot_id)
            if rec is None:
                return
            rec.telemetry, rec.telemetry_at = data, now
            rec.telemetry_count += 1
            emit = now - rec._last_event_at >= TELEMETRY_EVENT_PERIOD_S
            if emit:
                rec._last_event_at = now
        if emit:
            self.publish("telemetry", data)

    def note_request(self, robot_id: str, queue_ms: float, infer_ms: float) -> None:
        with self._lock:
            rec = self._record(robot_id)
            if rec is not None:
                rec.requests += 1
                rec.last_request_at = time.time()
                rec.last_queue_ms, rec.last_infer_ms = queue_ms, infer_ms

    def note_goal(self, goal: Goal) -> None:
        data = goal_dict(goal)
        with self._lock:
            rec = self._record(goal.robot_id)
            if rec is not None:
                rec.goal = data
                self._save_goals()
        self.publish("goal", data)

    # Readers --------------------------------------------------------------------------------

    def goal_of(self, robot_id: str) -> dict[str, Any] | None:
        with self._lock:
            rec = self._robots.get(robot_id)
            return None if rec is None else rec.goal

    def next_goal_seq(self, robot_id: str) -> int:
        goal = self.goal_of(robot_id)
        return 1 if goal is None else int(goal["seq"]) + 1

    def robots(self) -> list[dict[str, Any]]:
        now = time.time()
        with self._lock:
            return [
                rec.as_dict(now) for rec in sorted(self._robots.values(), key=lambda r: r.robot_id)
            ]

    def count(self) -> int:
        with self._lock:
            return len(self._robots)

    # Events ---------------------------------------------------------------------------------

    def subscribe(self) -> EventSubscription:
        sub = EventSubscription()
        with self._lock:
            self._subscribers.add(sub)
        return sub

    def unsubscribe(self, sub: EventSubscription) -> None:
        with self._lock:
            self._subscribers.discard(sub)

    def publish(self, kind: str, data: dict[str, Any]) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for sub in subscribers:
            sub.push(kind, data)
