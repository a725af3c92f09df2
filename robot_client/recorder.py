"""Record what robots publish into a training dataset (sim.dataset's zarr layout).

    diffuseloco record --out data/recorded.zarr --duration 60

Subscribes to every robot's `state` channel (s_t, the a_t applied after it, g_t, tick, episode) and
`telemetry` channel, and appends one dataset episode per (robot, episode). A gap in the ticks (a lost
sample, or a robot that restarted and reuses an episode number) closes the episode and opens a new
one, so every stored row still pairs s_t with the a_t that followed it. An episode that starts
after the robot's tick 0 (the recorder joined late, or a sample was lost) has no real history
before its first row: its first MAX_HISTORY rows are marked history-only (data/expert_id -1), so a
trainer never pads them as if the robot had just reset.

Fields the robot does not publish are filled as documented in the store's attrs (`goal_ranges` is
the span of the goals actually recorded, `default_goal` the robot's stand-in-place goal):
  data/expert_id          index into attrs["expert_names"], one name per robot: "robot:<id>"
  data/foot_contacts, data/base_lin_vel, data/base_ang_vel_true
                          from the telemetry of the same robot and tick; zeros where none arrived
  meta/episode_dynamics   unknown to a recorder: the nominal dynamics, attrs["dynamics_known"] False
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from protocol.codec import MAX_HISTORY, decode
from protocol.errors import ProtocolError
from protocol.keys import KeySpace
from protocol.messages import RobotState, Telemetry
from protocol.session import ZenohConfig
from protocol.spaces import GOAL_FIELDS

logger = logging.getLogger(__name__)

TELEMETRY_WINDOW = 256  # telemetry ticks kept per robot while waiting to be joined


@dataclass
class _Segment:
    robot_id: str
    episode: int
    ticks: list[int] = field(default_factory=list)
    states: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    goals: list[np.ndarray] = field(default_factory=list)
    contacts: list[np.ndarray] = field(default_factory=list)
    lin_vel: list[np.ndarray] = field(default_factory=list)
    ang_vel: list[np.ndarray] = field(default_factory=list)
    filled: list[bool] = field(default_factory=list)  # telemetry joined into the row

    def __len__(self) -> int:
        return len(self.ticks)


def _expert_ids(seg: _Segment, robot_index: int) -> np.ndarray:
    """data/expert_id of one recorded episode: the robot's index, except that an episode joined
    after tick 0 keeps its first MAX_HISTORY rows as history only (its real past is unknown)."""
    from sim.dataset import HISTORY_ONLY_ID

    ids = np.full(len(seg), robot_index, np.int32)
    if seg.ticks[0] != 0:
        ids[:MAX_HISTORY] = HISTORY_ONLY_ID
    return ids


class EpisodeRecorder:
    """Collects RobotState (and Telemetry) samples into episodes. Thread-safe; no Zenoh inside."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._open: dict[str, _Segment] = {}  # robot id -> its current episode
        self._closed: list[_Segment] = []
        self._telemetry: dict[str, dict[int, Telemetry]] = {}
        self.samples = 0
        self.rejected = 0

    def add_state(self, msg: RobotState) -> None:
        with self._lock:
            self.samples += 1
            seg = self._open.get(msg.robot_id)
            window = self._telemetry.setdefault(msg.robot_id, {})
            if seg is not None and (seg.episode != msg.episode or msg.tick <= seg.ticks[-1]):
                # Telemetry carries no episode number: what an earlier episode (or an earlier run
                # of a restarted robot) left unjoined would fill this one's rows of the same ticks.
                window.clear()
            if seg is not None and (seg.episode != msg.episode or msg.tick != seg.ticks[-1] + 1):
                self._close(msg.robot_id)
                seg = None
            if seg is None:
                seg = _Segment(msg.robot_id, msg.episode)
                self._open[msg.robot_id] = seg
            self._append(seg, msg, window.pop(msg.tick, None))

    def add_telemetry(self, msg: Telemetry) -> None:
        with self._lock:
            window = self._telemetry.setdefault(msg.robot_id, {})
            window[msg.tick] = msg
            seg = self._open.get(msg.robot_id)
            if seg is not None and seg.ticks and seg.ticks[-1] == msg.tick and not seg.filled[-1]:
                # Telemetry of the last stored state came after it (the robot publishes the state
                # first): fill the row in place; joined, it must not wait for a later row.
                self._fill_last(seg, msg)
                window.pop(msg.tick, None)
            while len(window) > TELEMETRY_WINDOW:
                window.pop(next(iter(window)))

    def reject(self) -> None:
        with self._lock:
            self.rejected += 1

    def episodes(self) -> list[_Segment]:
        """Closed episodes plus the open ones (non-empty), in the order they started."""
        with self._lock:
            return [s for s in self._closed + list(self._open.values()) if len(s)]

    def write(self, path: str | Path) -> dict[str, Any]:
        """Write everything recorded so far as a dataset at `path` (overwriting). Returns a summary."""
        from sim.dataset import DatasetAttrs, write_dataset
        from sim.randomization import Dynamics

        episodes = self.episodes()
        names = sorted({f"robot:{s.robot_id}" for s in episodes})
        index = {n: i for i, n in enumerate(names)}
        lengths = [len(s) for s in episodes]
        ids = [index[f"robot:{s.robot_id}"] for s in episodes]
        data = {
            "state": [np.stack(s.states) for s in episodes],
            "action": [np.stack(s.actions) for s in episodes],
            "goal": [np.stack(s.goals) for s in episodes],
            "expert_id": [_expert_ids(s, i) for s, i in zip(episodes, ids, strict=True)],
            "foot_contacts": [np.stack(s.contacts) for s in episodes],
            "base_lin_vel": [np.stack(s.lin_vel) for s in episodes],
            "base_ang_vel_true": [np.stack(s.ang_vel) for s in episodes],
        }
        goals = np.concatenate(data["goal"]) if episodes else np.zeros((0, 3), np.float32)
        goal_ranges = {
            name: [float(goals[:, i].min()), float(goals[:, i].max())] if len(goals) else [0.0, 0.0]
            for i, name in enumerate(GOAL_FIELDS)
        }
        nominal = Dynamics.nominal().to_array()
        dynamics = np.tile(nominal, (len(episodes), 1))
        attrs = DatasetAttrs.go1(
            names,
            goal_ranges,  # what was commanded while recording
            source="recorded",
            dynamics_known=False,
            robot_episodes=[[s.robot_id, s.episode, s.ticks[0]] for s in episodes],
        )
        write_dataset(path, data, lengths, ids, dynamics, Dynamics.field_names(), attrs)
        return {
            "out": str(path),
            "episodes": len(episodes),
            "transitions": int(sum(lengths)),
            "robots": sorted({s.robot_id for s in episodes}),
            "samples": self.samples,
            "rejected": self.rejected,
        }

    # ----------------------------------------------------------------- internals
    def _close(self, robot_id: str) -> None:
        seg = self._open.pop(robot_id, None)
        if seg is not None and len(seg):
            self._closed.append(seg)

    @staticmethod
    def _append(seg: _Segment, msg: RobotState, tel: Telemetry | None) -> None:
        seg.ticks.append(msg.tick)
        seg.states.append(np.asarray(msg.state, np.float32))
        seg.actions.append(np.asarray(msg.action, np.float32))
        seg.goals.append(np.asarray(msg.goal, np.float32))
        seg.filled.append(tel is not None)
        if tel is None:
            seg.contacts.append(np.zeros(4, np.uint8))
            seg.lin_vel.append(np.zeros(3, np.float32))
            seg.ang_vel.append(np.zeros(3, np.float32))
        else:
            seg.contacts.append(np.asarray(tel.contacts, np.uint8))
            seg.lin_vel.append(np.asarray(tel.base_lin_vel, np.float32))
            seg.ang_vel.append(np.asarray(tel.base_ang_vel, np.float32))

    @staticmethod
    def _fill_last(seg: _Segment, tel: Telemetry) -> None:
        seg.contacts[-1] = np.asarray(tel.contacts, np.uint8)
        seg.lin_vel[-1] = np.asarray(tel.base_lin_vel, np.float32)
        seg.ang_vel[-1] = np.asarray(tel.base_ang_vel, np.float32)
        seg.filled[-1] = True


def record(
    zenoh: ZenohConfig,
    out: str | Path,
    duration: float | None = None,
    prefix: str = "diffuseloco",
    stop: threading.Event | None = None,
) -> dict[str, Any]:
    """Record until `duration` seconds pass or `stop` is set, then write the dataset at `out`."""
    from protocol.session import open_session

    keys = KeySpace(prefix)
    recorder = EpisodeRecorder()
    stop = stop or threading.Event()

    def on_state(sample: Any) -> None:
        try:
            recorder.add_state(decode(sample.payload.to_bytes(), expect=RobotState))
        except ProtocolError as exc:
            logger.warning("bad robot state on %s: %s", sample.key_expr, exc)
            recorder.reject()

    def on_telemetry(sample: Any) -> None:
        try:
            recorder.add_telemetry(decode(sample.payload.to_bytes(), expect=Telemetry))
        except ProtocolError as exc:
            logger.warning("bad telemetry on %s: %s", sample.key_expr, exc)
            recorder.reject()

    with open_session(zenoh) as session:
        state_sub = session.declare_subscriber(keys.state_all(), on_state)
        telemetry_sub = session.declare_subscriber(keys.telemetry_all(), on_telemetry)
        deadline = None if duration is None else time.monotonic() + duration
        try:
            while not stop.is_set():
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    break
                stop.wait(0.2 if left is None else min(0.2, left))
        finally:
            state_sub.undeclare()
            telemetry_sub.undeclare()
    return recorder.write(out)
