"""Log a robot run for the Rerun viewer (optional extra: `pip install -e '.[rerun]'`).

    diffuseloco demo --rerun demo.rrd                           # then: rerun demo.rrd
    diffuseloco robot --rerun rerun+http://127.0.0.1:9876/proxy # a running viewer (`rerun`)
    diffuseloco eval --policy expert:trot --goal 0.5,0,0.27 --trials 1 --rerun eval.rrd

Entities, under one root per robot (or per evaluation trial):
    {root}/world/trunk/...               the Go1's MJCF primitive geoms (sim.robot_geometry), one
                                         entity per body, posed every tick from base pose + joints
    {root}/world/goal_velocity           the commanded velocity, an arrow from the trunk (m/s as m)
    {root}/joints/target|measured        rad, one series per joint (JOINT_NAMES); the target is
                                         the PD target applied at that tick
    {root}/velocity/vx|yaw_rate          m/s, rad/s: two series, commanded and measured
    {root}/goal/height                   m
    {root}/contacts                      one series per foot (LEGS): 1 on the ground, 0 in the air
    {root}/mode                          0 policy, 1 plan_buffer, 2 safe; {root}/mode_log on changes
    {root}/latency_ms                    round trip of the last plan (robot and served policies)
Timelines: `tick` (control ticks) and `time` (simulated seconds). Logging adds about twenty SDK
calls to every control tick, so it is opt-in.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from protocol.messages import RobotMode
from protocol.spaces import JOINT_NAMES, LEGS

MODE_CODES: dict[str, int] = {m.value: i for i, m in enumerate(RobotMode)}


def require_rerun() -> Any:
    """The `rerun` module; RuntimeError saying how to install it when the extra is missing."""
    try:
        import rerun
    except ImportError as exc:
        raise RuntimeError(
            "--rerun needs the rerun extra: pip install -e '.[rerun]' (rerun-sdk)"
        ) from exc
    return rerun


def _mat(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s * k + (1 - c) * (k @ k)


@dataclass(frozen=True)
class RobotSample:
    """One tick of what is logged; arrays in JOINT_NAMES / LEGS order."""

    tick: int
    time: float  # s
    base_pos: np.ndarray  # (3,) world, m
    base_quat: np.ndarray  # (4,) wxyz
    joint_pos: np.ndarray  # (12,) rad, measured
    joint_target: np.ndarray  # (12,) rad, the PD targets applied
    base_lin_vel: np.ndarray  # (3,) body frame, m/s
    base_ang_vel: np.ndarray  # (3,) body frame, rad/s
    goal: np.ndarray  # (3,) vx, yaw_rate, height
    contacts: np.ndarray  # (4,) bool
    mode: str = RobotMode.POLICY.value
    latency_ms: float = -1.0  # < 0: none


class RerunLog:
    """One recording (a .rrd file, or a viewer's `rerun+http://...` address) of any number of
    robots or trials; each `root` gets the robot geometry once, then a `RobotSample` per tick."""

    def __init__(self, target: str, application: str = "diffuseloco") -> None:
        if not target:
            raise ValueError("`target` must be a .rrd path or a rerun+http:// address. Got ''.")
        self._rr = require_rerun()
        self.rec = self._rr.RecordingStream(application)
        if target.startswith(("rerun://", "rerun+http://", "rerun+https://")):
            self.rec.connect_grpc(target)
        else:
            Path(target).parent.mkdir(parents=True, exist_ok=True)
            self.rec.save(target)
        self.target = target
        from sim.robot_geometry import robot_geometry

        self._geometry = robot_geometry()
        self._paths = self._body_paths()
        self._rot = [_mat(b["quat"]) for b in self._geometry["bodies"]]
        self._roots: set[str] = set()
        self._modes: dict[str, str] = {}

    def _body_paths(self) -> list[str]:
        paths: list[str] = []
        for body in self._geometry["bodies"]:
            parent = "world" if body["parent"] < 0 else paths[body["parent"]]
            paths.append(f"{parent}/{body['name']}")
        return paths

    def _log_geometry(self, root: str) -> None:
        rr = self._rr
        for i, geom in enumerate(self._geometry["geoms"]):
            path = f"{root}/{self._paths[geom['body']]}/geom_{i}"
            w, x, y, z = geom["quat"]
            self.rec.log(
                path,
                rr.Transform3D(
                    translation=geom["pos"], quaternion=rr.Quaternion(xyzw=[x, y, z, w])
                ),
                static=True,
            )
            colour = [int(255 * c) for c in geom["rgba"]]
            size = geom["size"]
            kind = geom["type"]
            if kind == "box":
                shape = rr.Boxes3D(half_sizes=[size], colors=[colour], fill_mode="solid")
            elif (
                kind == "capsule"
            ):  # Rerun's capsule runs from z = 0 to z = length; MuJoCo's is centred
                shape = rr.Capsules3D(
                    lengths=[2 * size[1]],
                    radii=[size[0]],
                    translations=[[0, 0, -size[1]]],
                    colors=[colour],
                )
            elif kind == "cylinder":
                shape = rr.Cylinders3D(
                    lengths=[2 * size[1]], radii=[size[0]], colors=[colour], fill_mode="solid"
                )
            else:  # sphere (the feet)
                r = size[0]
                shape = rr.Ellipsoids3D(half_sizes=[[r, r, r]], colors=[colour], fill_mode="solid")
            self.rec.log(path, shape, static=True)
        # Series names once: each per-tick log below is one call for a whole group of series,
        # since a call costs tens of microseconds inside a 20 ms control tick.
        for path, names in (
            ("joints/target", JOINT_NAMES),
            ("joints/measured", JOINT_NAMES),
            ("velocity/vx", ("commanded", "measured")),
            ("velocity/yaw_rate", ("commanded", "measured")),
            ("contacts", LEGS),
        ):
            self.rec.log(f"{root}/{path}", rr.SeriesLines(names=list(names)), static=True)

    def log(self, root: str, s: RobotSample) -> None:
        """Log one tick of the robot (or trial) at `root`."""
        rr, rec = self._rr, self.rec
        if root not in self._roots:
            self._roots.add(root)
            self._log_geometry(root)
        rec.set_time("tick", sequence=int(s.tick))
        rec.set_time("time", duration=float(s.time))
        for i, body in enumerate(self._geometry["bodies"]):
            if body["parent"] < 0:
                translation, rot = s.base_pos, _mat(s.base_quat)
            else:
                translation, rot = body["pos"], self._rot[i]
            if body["joint"] is not None:
                rot = rot @ _axis_angle(body["axis"], float(s.joint_pos[body["joint"]]))
            rec.log(f"{root}/{self._paths[i]}", rr.Transform3D(translation=translation, mat3x3=rot))
        heading = _mat(s.base_quat) @ np.array([s.goal[0], 0.0, 0.0])
        rec.log(
            f"{root}/world/goal_velocity",
            rr.Arrows3D(origins=[s.base_pos], vectors=[heading], colors=[[21, 101, 192]]),
        )
        rec.log(f"{root}/joints/target", rr.Scalars(np.asarray(s.joint_target, np.float64)))
        rec.log(f"{root}/joints/measured", rr.Scalars(np.asarray(s.joint_pos, np.float64)))
        rec.log(f"{root}/velocity/vx", rr.Scalars([float(s.goal[0]), float(s.base_lin_vel[0])]))
        rec.log(
            f"{root}/velocity/yaw_rate", rr.Scalars([float(s.goal[1]), float(s.base_ang_vel[2])])
        )
        rec.log(f"{root}/contacts", rr.Scalars(np.asarray(s.contacts, np.float64)))
        rec.log(f"{root}/goal/height", rr.Scalars(float(s.goal[2])))
        rec.log(f"{root}/mode", rr.Scalars(float(MODE_CODES.get(s.mode, -1))))
        if self._modes.get(root) != s.mode:
            self._modes[root] = s.mode
            rec.log(f"{root}/mode_log", rr.TextLog(f"mode {s.mode}"))
        if s.latency_ms >= 0:
            rec.log(f"{root}/latency_ms", rr.Scalars(float(s.latency_ms)))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


class TrialLogger:
    """`sim.evaluation.rollout`'s `on_step` hook: logs each tick of one trial at `root`. The PD
    targets are the action the env applied; latency is a served policy's last round trip."""

    def __init__(self, log: RerunLog, root: str, goal: np.ndarray, policy: Any = None) -> None:
        from sim.evaluation.policies import ServedPolicy

        self.log, self.root, self.goal, self.policy = log, root, np.asarray(goal), policy
        self._served = isinstance(policy, ServedPolicy)

    def __call__(self, env: Any, obs: Any) -> None:
        round_trips = self.policy.round_trip_ms if self._served else None
        self.log.log(
            self.root,
            RobotSample(
                tick=obs.tick,
                time=obs.time,
                base_pos=obs.base_pos,
                base_quat=obs.base_quat,
                joint_pos=obs.joint_pos,
                joint_target=env.previous_action,
                base_lin_vel=obs.base_lin_vel_body,
                base_ang_vel=obs.base_ang_vel_body,
                goal=self.goal,
                contacts=obs.foot_contacts,
                latency_ms=float(round_trips[-1]) if round_trips else -1.0,
            ),
        )
