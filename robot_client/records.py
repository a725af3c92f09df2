"""What a run leaves behind: one record per tick and a summary with the loop's health counters."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

# Round trips kept for the percentiles: one hour at 50 Hz. A run with no end (`--duration 0`)
# would otherwise grow by one float per reply and series for as long as the robot walks.
LATENCY_WINDOW = 180_000


def _latency_window() -> deque[float]:
    return deque(maxlen=LATENCY_WINDOW)


@dataclass(frozen=True, eq=False)
class TickRecord:
    """One control tick: the measurement, the action applied after it, and where the action came from."""

    index: int  # global tick counter of the run
    episode: int
    tick: int  # t within the episode
    mode: str  # RobotMode value
    state: np.ndarray  # (30,) s_t
    action: np.ndarray  # (12,) a_t applied
    goal: np.ndarray  # (3,) g_t
    plan_seq: int  # -1 in SAFE
    plan_tick: int  # start tick of the plan used, -1 in SAFE
    plan_index: int  # t - plan_tick, -1 in SAFE
    blend: float  # weight of the plan's row in `action` (1 unless re-entering from SAFE)
    plan_action: np.ndarray | None  # the plan's row before blending
    deadline_miss: bool  # a request was due for this tick and no plan made for it had arrived
    base_lin_vel: np.ndarray  # (3,) m/s true, base frame
    foot_contacts: np.ndarray  # (4,) bool, FR FL RR RL
    fallen: bool
    lag_ms: float  # how late the tick started (real time)


@dataclass
class RunSummary:
    """Counters of one `RobotClient.run`; `records` is empty when the config disables them."""

    robot_id: str
    lockstep: bool
    realtime_factor: float
    control_dt: float = 0.02  # s per tick
    ticks: int = 0
    episodes: int = 0
    falls: int = 0
    deadline_misses: int = 0
    requests_sent: int = 0
    replies: int = 0  # decoded InferenceReplies, applied or not
    accepted: int = 0
    dropped: dict[str, int] = field(
        default_factory=dict
    )  # stale, duplicate, mismatched, old_episode
    errors: dict[str, int] = field(default_factory=dict)  # by error code
    mode_ticks: dict[str, int] = field(default_factory=dict)
    mode_changes: dict[str, int] = field(default_factory=dict)
    # The last LATENCY_WINDOW replies: request sent -> reply received, and the queue_ms + infer_ms
    # the server reports.
    latencies_ms: deque[float] = field(default_factory=_latency_window)
    server_ms: deque[float] = field(default_factory=_latency_window)
    distance_m: float = 0.0  # path length of the base in the horizontal plane
    displacement_m: float = 0.0  # sum over episodes of the straight-line distance start -> end
    wall_s: float = 0.0
    overruns: int = 0  # real-time ticks that started more than one period late
    checkpoint_ids: list[str] = field(default_factory=list)
    final_goal: list[float] = field(default_factory=list)  # vx, yaw_rate, height at the last tick
    records: list[TickRecord] = field(default_factory=list)

    @property
    def deadline_miss_rate(self) -> float:
        """Misses per tick that had a request due (every tick but each episode's tick 0)."""
        due = self.ticks - self.episodes
        return self.deadline_misses / due if due > 0 else 0.0

    def latency_percentiles(self, server: bool = False) -> dict[str, float]:
        """p50/p90/p99/max of the last LATENCY_WINDOW round trips (or of the server's own queue +
        inference time)."""
        values = self.server_ms if server else self.latencies_ms
        if not values:
            return {}
        lat = np.asarray(values)
        out = {f"p{q}": float(np.percentile(lat, q)) for q in (50, 90, 99)}
        out["max"] = float(lat.max())
        return out

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly summary without the per-tick records."""
        return {
            "robot_id": self.robot_id,
            "lockstep": self.lockstep,
            "realtime_factor": self.realtime_factor,
            "ticks": self.ticks,
            "simulated_s": round(self.ticks * self.control_dt, 3),
            "wall_s": round(self.wall_s, 3),
            "episodes": self.episodes,
            "falls": self.falls,
            "deadline_misses": self.deadline_misses,
            "deadline_miss_rate": round(self.deadline_miss_rate, 5),
            "requests_sent": self.requests_sent,
            "replies": self.replies,
            "accepted": self.accepted,
            "dropped": dict(self.dropped),
            "errors": dict(self.errors),
            "mode_ticks": dict(self.mode_ticks),
            "mode_changes": dict(self.mode_changes),
            "latency_ms": {k: round(v, 3) for k, v in self.latency_percentiles().items()},
            "server_ms": {k: round(v, 3) for k, v in self.latency_percentiles(True).items()},
            "distance_m": round(self.distance_m, 3),
            "displacement_m": round(self.displacement_m, 3),
            "overruns": self.overruns,
            "checkpoint_ids": list(self.checkpoint_ids),
            "final_goal": list(self.final_goal),
        }

    def format(self) -> str:
        """A few human-readable lines for the CLI."""
        lat = self.latency_percentiles()
        lat_text = ", ".join(f"{k} {v:.2f} ms" for k, v in lat.items()) or "none"
        srv = self.latency_percentiles(server=True)
        srv_text = ", ".join(f"{k} {v:.2f} ms" for k, v in srv.items()) or "none"
        modes = ", ".join(f"{k} {v}" for k, v in sorted(self.mode_ticks.items()))
        return "\n".join(
            [
                f"robot {self.robot_id}: {self.ticks} ticks ({self.ticks * self.control_dt:.1f} s simulated, "
                f"{self.wall_s:.1f} s wall), {self.episodes} episode(s), {self.falls} fall(s)",
                f"walked {self.distance_m:.2f} m (net {self.displacement_m:.2f} m); "
                f"last goal {[round(g, 3) for g in self.final_goal]}",
                f"deadline misses {self.deadline_misses} ({100 * self.deadline_miss_rate:.2f} %), "
                f"overruns {self.overruns}",
                f"ticks per mode: {modes}; mode changes: {self.mode_changes}",
                f"replies {self.replies}, accepted {self.accepted}, dropped {self.dropped}, "
                f"errors {self.errors}",
                f"round trip: {lat_text}",
                f"server queue+inference: {srv_text}; checkpoints {self.checkpoint_ids or ['-']}",
            ]
        )
