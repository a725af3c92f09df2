"""The robot loop (docs/architecture.md §4): measure, ask for the next plan, apply this tick's action, step.

At each tick t of an episode:

    1. the clock lets tick t begin (real time: wall clock; lockstep: at once); s_t is now measured
    2. token t = (s_t, a_{t-1}, g_t) enters the history and the request for tick t+1 goes out, so the
       server has one whole period to answer while the robot executes a_t (with the heading hold on,
       g_t's yaw rate carries its correction: sim.heading_hold)
    3. (lockstep only) wait for the answer to the request for tick t, sent one tick earlier
    4. answers received so far enter the plan buffer (matched by seq and tick; stale, duplicate and
       mismatched ones are dropped and counted)
    5. the mode machine picks a_t: row 0 of a fresh plan, a later row of an older one, or SAFE
    6. RobotState (s_t, a_t, g_t) and Telemetry are published; the simulator applies a_t for one period

    client = RobotClient(RobotClientConfig(robot_id="go1", lockstep=True))
    summary = client.run(duration=10.0)   # RunSummary with per-tick records
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from protocol.codec import MAX_HISTORY
from protocol.keys import KeySpace
from protocol.messages import InferenceRequest, RobotMode, RobotState, Telemetry
from protocol.spaces import NUM_JOINTS
from robot_client.clock import Clock, LockstepClock, RealTimeClock
from robot_client.config import RobotClientConfig
from robot_client.gait_monitor import GaitMonitor
from robot_client.modes import Decision, ModeMachine
from robot_client.plan_buffer import Plan, PlanBuffer, Verdict
from robot_client.records import RunSummary, TickRecord
from robot_client.transport import Received, ZenohTransport

logger = logging.getLogger(__name__)

_Q = slice(0, NUM_JOINTS)  # joint positions in the state vector
_QD = slice(NUM_JOINTS, 2 * NUM_JOINTS)  # joint velocities


def episode_randomness(seed: int) -> tuple[np.random.Generator, int]:
    """The dynamics generator and the env seed (kick timing, sensor noise) of one episode, from
    independent child streams: seeded alike, the env's first kick-timing draw would reuse the
    number that switched kicks on, so the first kick would always come early."""
    dynamics_seq, env_seq = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(dynamics_seq), int(env_seq.generate_state(1)[0])


@dataclass(frozen=True)
class _Pending:
    tick: int
    episode: int
    sent_at: float  # time.monotonic()


class RobotClient:
    """One simulated Go1 driven by a remote policy. `run()` may be called more than once."""

    def __init__(
        self,
        config: RobotClientConfig,
        env: Any = None,
        transport: ZenohTransport | None = None,
        clock: Clock | None = None,
        stop: threading.Event | None = None,
    ) -> None:
        """`env`, `transport` and `clock` default to the simulator, Zenoh and the config's clock;
        `stop` aborts a client-mode session that is still waiting for its router."""
        from sim.env import EnvConfig, Go1Env
        from sim.heading_hold import HeadingHold, HeadingHoldConfig
        from sim.history import ProprioHistory
        from sim.stand_hold import StandHold, StandHoldConfig, StandPose

        self.config = config
        self.keys = KeySpace(config.prefix)
        self.env = env if env is not None else Go1Env(EnvConfig(control_dt=config.control_dt))
        self._owns_transport = transport is None
        self.transport = transport or ZenohTransport(
            config.zenoh,
            self.keys,
            config.robot_id,
            stop=stop,
            trusted_servers=tuple(t.strip() for t in config.trusted_servers),
        )
        if clock is None:
            clock = (
                LockstepClock(config.reply_timeout)
                if config.lockstep
                else RealTimeClock(config.control_dt, config.realtime_factor)
            )
        self.clock = clock
        stand_pose = StandPose.go1(float(self.env.kp))  # SAFE's and the stand hold's stand
        self.stand_action = stand_pose.pose  # also a_{-1}, the action before tick 0
        self.modes = ModeMachine(config.safety, stand_pose)
        # Room for any h a checkpoint may have, so a swap to a longer h gets real tokens at once.
        self.history = ProprioHistory(MAX_HISTORY, self.stand_action)
        self.request_history = config.history  # h sent: the setting until the server names one
        self.gait = GaitMonitor()
        self.heading = HeadingHold(HeadingHoldConfig(gain=config.heading_gain), config.control_dt)
        self.stand = StandHold(
            StandHoldConfig(after=config.stand_after), stand_pose, config.control_dt
        )
        self.buffer = PlanBuffer()
        self.episode = -1
        self.seq = 0
        self.deadline_misses = 0
        self.horizon = 4  # n, learned from the first reply; sizes the query timeout
        self.latency_ms = -1.0
        self.checkpoint_id = ""
        self._pending: dict[int, _Pending] = {}
        self._episode_first_seq = 1
        self._request_for_tick: dict[int, int] = {}  # tick -> seq, current episode
        self._obs: Any = None
        self._t = 0
        self._prev_action = self.stand_action.copy()
        self._episode_start_xy = np.zeros(2)
        self._summary: RunSummary | None = None
        self._video: Any = None
        self._rerun: Any = None

    # ----------------------------------------------------------------- public
    def run(
        self,
        duration: float | None = None,
        ticks: int | None = None,
        stop: threading.Event | None = None,
    ) -> RunSummary:
        """Run `ticks` ticks (or `duration` simulated seconds; forever if neither) or until `stop`."""
        if ticks is None and duration is not None:
            ticks = max(1, round(duration / self.config.control_dt))
        summary = RunSummary(
            self.config.robot_id,
            self.config.lockstep,
            self.config.realtime_factor,
            self.config.control_dt,
        )
        self._summary = summary
        if self.config.video_path and self._video is None:
            from robot_client.video import VideoWriter

            self._video = VideoWriter(self.config.video_path, self.env, self.config)
        if self.config.rerun and self._rerun is None:
            from sim.rerun_log import RerunLog

            self._rerun = RerunLog(self.config.rerun)
        if self.config.startup_wait > 0 and not self.transport.wait_for_policy(
            self.config.startup_wait, stop
        ):
            logger.warning(
                "no policy server reachable after %.1f s; starting in SAFE",
                self.config.startup_wait,
            )
        started = time.monotonic()
        self._begin_episode()
        self.clock.start()
        index = 0
        try:
            while ticks is None or index < ticks:
                if stop is not None and stop.is_set():
                    break
                self._tick(index)
                index += 1
        finally:
            self._end_episode_distance()
            summary.wall_s = time.monotonic() - started
            summary.overruns = self.clock.overruns
            summary.mode_changes = self._mode_changes()
            if self._video is not None:
                self._video.close()
                self._video = None
            if self._rerun is not None:
                self._rerun.close()
                self._rerun = None
        return summary

    def close(self) -> None:
        if self._owns_transport:
            self.transport.close()

    def __enter__(self) -> RobotClient:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    # ----------------------------------------------------------------- one tick
    def _tick(self, index: int) -> None:
        summary = self._summary
        lag = self.clock.wait_for_tick(index)
        t, obs = self._t, self._obs
        goal = self._goal()
        if t == 0:
            self.history.reset()  # token 0 = (s_0, a_{-1} = stand, g_0) pads the whole history
        self.history.push(obs.state, self._prev_action if t > 0 else None, self._policy_goal(goal))
        self._send_request(t + 1, index + 1)
        self.clock.wait_for_reply(self.transport.inbox, self._request_for_tick.get(t))
        self._absorb(self.transport.inbox.drain(), t)
        decision = self.modes.decide(self.buffer.lookup(t), obs.state[_Q], obs.state[_QD])
        if decision.mode is RobotMode.SAFE:
            self.heading.reset()  # a robot standing in SAFE owes no heading when plans resume
        miss = t > 0 and decision.mode is not RobotMode.POLICY
        decision = self._stand_hold(decision, goal)
        self.deadline_misses += miss
        summary.deadline_misses += miss
        summary.ticks += 1
        summary.final_goal = [float(g) for g in goal]
        summary.mode_ticks[decision.mode.value] = summary.mode_ticks.get(decision.mode.value, 0) + 1
        if self.config.publish:
            self._publish(t, obs, decision, goal)
        if self.config.keep_records:
            summary.records.append(self._record(index, t, obs, decision, goal, miss, lag))
        speed_xy = float(np.hypot(*obs.base_lin_vel_body[:2]))
        summary.distance_m += speed_xy * self.config.control_dt
        if self._video is not None:
            self._video.maybe_capture(index)
        if self._rerun is not None:
            self._log_rerun(index, obs, decision, goal)
        self._prev_action = decision.action
        self._obs = self.env.step(decision.action)
        self._t = t + 1
        self._prune_pending(self._t)
        if self._obs.fallen:
            summary.falls += 1
            logger.warning(
                "robot %s fell at episode %d tick %d", self.config.robot_id, self.episode, self._t
            )
            if self.config.publish:
                self._publish_telemetry(self._t, self._obs, decision.mode, goal)
            if self.config.reset_on_fall:
                self._end_episode_distance()
                self._begin_episode()
        elif self.config.episode_ticks is not None and self._t >= self.config.episode_ticks:
            self._end_episode_distance()
            self._begin_episode()

    # ----------------------------------------------------------------- episodes
    def _begin_episode(self) -> None:
        from sim.randomization import Dynamics, sample_dynamics

        self.episode += 1
        dynamics_rng, env_seed = episode_randomness(self.config.seed + self.episode)
        dynamics = sample_dynamics(dynamics_rng) if self.config.randomize else Dynamics.nominal()
        self._obs = self.env.reset(seed=env_seed, dynamics=dynamics)
        self._t = 0
        self._prev_action = self.stand_action.copy()
        self.buffer.clear()
        self._pending.clear()
        self._request_for_tick.clear()
        self._episode_first_seq = self.seq + 1
        self.modes.reset(self._obs.state[_Q])
        self.gait.reset()
        self.heading.reset()
        self.stand.reset()
        self._episode_start_xy = self._base_xy()
        if self._summary is not None:
            self._summary.episodes += 1

    def _end_episode_distance(self) -> None:
        if self._summary is not None:
            delta = self._base_xy() - self._episode_start_xy
            self._summary.displacement_m += float(np.hypot(*delta))

    def _base_xy(self) -> np.ndarray:
        truth = getattr(self.env, "truth", None)
        return np.asarray(truth().base_pos[:2], dtype=np.float64) if truth else np.zeros(2)

    def _mode_changes(self) -> dict[str, int]:
        """Entries into each mode: the mode machine's, and the stand hold's when it is on."""
        changes = dict(self.modes.mode_changes)
        if self.stand.enabled:
            changes[RobotMode.STAND.value] = self.stand.holds
        return changes

    def _stand_hold(self, decision: Decision, goal: np.ndarray) -> Decision:
        """The stand hold's say over this tick's action (sim.stand_hold): SAFE keeps the stand
        while no plan comes; otherwise a lasting stop goal makes the robot hold its stand pose."""
        if decision.mode is RobotMode.SAFE or not self.stand.enabled:
            self.stand.reset()
            return decision
        action, held = self.stand.act(goal, self._obs.state, decision.action)
        if held:
            return Decision(RobotMode.STAND, action, -1, -1, -1, 0.0, None)
        # The policy's action, blended back in after a hold when reentry_ticks > 0.
        return dataclasses.replace(decision, action=action)

    def _goal(self) -> np.ndarray:
        goal = self.transport.goals.get()
        if goal is None:
            return np.asarray(self.config.default_goal, dtype=np.float32)
        return goal.as_array()

    def _policy_goal(self, goal: np.ndarray) -> np.ndarray:
        """The goal the policy is asked for: the goal in force, its yaw rate corrected by the
        heading hold and kept inside the active checkpoint's yaw-rate range once that is known."""
        ranges = self.transport.goals.ranges
        self.heading.yaw_rate_range = None if ranges is None else ranges.get("yaw_rate")
        return self.heading.policy_goal(self._obs.state, goal).astype(np.float32)

    # ----------------------------------------------------------------- requests and replies
    def _send_request(self, tick: int, index: int) -> None:
        self.seq += 1
        states, actions, goals = self.history.arrays(self._follow_checkpoint_history())
        request = InferenceRequest(
            robot_id=self.config.robot_id,
            seq=self.seq,
            tick=tick,
            sent_at=time.time(),
            deadline=self.clock.deadline(index),
            states=states,
            actions=actions,
            goals=goals,
        )
        self._pending[self.seq] = _Pending(tick, self.episode, time.monotonic())
        self._request_for_tick[tick] = self.seq
        self._summary.requests_sent += 1
        self.transport.request(request, self.clock.query_timeout(self.horizon))

    def _follow_checkpoint_history(self) -> int:
        """The h the active checkpoint wants (the `history` setting until the server names one)."""
        active = self.transport.checkpoint_history.get()
        if active is not None and active.history != self.request_history:
            self.request_history = active.history
            logger.info(
                "active checkpoint %s has h=%d; requests now carry %d tokens",
                active.checkpoint_id,
                active.history,
                active.history,
            )
        return self.request_history

    def _absorb(self, items: list[Received], now_tick: int) -> None:
        summary = self._summary
        for item in items:
            if item.reply is None:
                code = item.error_code or "unknown"
                summary.errors[code] = summary.errors.get(code, 0) + 1
                continue
            reply = item.reply
            summary.replies += 1
            pending = self._pending.get(item.request_seq)
            if pending is None or pending.episode != self.episode:
                old = item.request_seq < self._episode_first_seq
                self._drop("old_episode" if old else "stale")
                continue
            if (
                reply.seq != item.request_seq
                or reply.tick != pending.tick
                or reply.robot_id != self.config.robot_id
            ):
                self._drop("mismatched")
                continue
            latency = (item.received_at - pending.sent_at) * 1e3
            summary.latencies_ms.append(latency)
            summary.server_ms.append(reply.queue_ms + reply.infer_ms)
            plan = Plan(reply.seq, reply.tick, reply.actions, reply.checkpoint_id, latency)
            verdict = self.buffer.offer(plan, now_tick)
            if verdict is not Verdict.ACCEPTED:
                self._drop(verdict.value)
                continue
            summary.accepted += 1
            self.horizon = plan.horizon
            self.latency_ms = latency
            if reply.checkpoint_id != self.checkpoint_id:
                self.checkpoint_id = reply.checkpoint_id
                summary.checkpoint_ids.append(reply.checkpoint_id)

    def _drop(self, reason: str) -> None:
        self._summary.dropped[reason] = self._summary.dropped.get(reason, 0) + 1

    def _prune_pending(self, now_tick: int) -> None:
        # Keep an entry long enough to recognise its duplicates; a plan older than 64 ticks is useless.
        old = [s for s, p in self._pending.items() if p.tick < now_tick - 64]
        for seq in old:
            del self._pending[seq]
        for tick in [k for k in self._request_for_tick if k < now_tick - 64]:
            del self._request_for_tick[tick]

    # ----------------------------------------------------------------- publications
    def _publish(self, t: int, obs: Any, decision: Decision, goal: np.ndarray) -> None:
        now = time.time()
        self.transport.publish_state(
            RobotState(
                robot_id=self.config.robot_id,
                episode=self.episode,
                tick=t,
                time=now,
                state=obs.state,
                action=decision.action.astype(np.float32),
                goal=goal,
            )
        )
        self._publish_telemetry(t, obs, decision.mode, goal, now)

    def _publish_telemetry(
        self, t: int, obs: Any, mode: RobotMode, goal: np.ndarray, now: float | None = None
    ) -> None:
        self.transport.publish_telemetry(
            Telemetry(
                robot_id=self.config.robot_id,
                tick=t,
                time=now if now is not None else time.time(),
                base_lin_vel=np.asarray(obs.base_lin_vel_body, dtype=np.float32),
                base_ang_vel=np.asarray(obs.base_ang_vel_body, dtype=np.float32),
                goal=goal,
                contacts=[bool(c) for c in obs.foot_contacts],
                mode=mode.value,
                latency_ms=float(self.latency_ms),
                deadline_misses=self.deadline_misses,
                mode_changes=self._mode_changes(),
                checkpoint_id=self.checkpoint_id,
                fallen=bool(obs.fallen),
                base_pos=np.asarray(obs.base_pos, dtype=np.float32),
                base_quat=np.asarray(obs.base_quat, dtype=np.float32),
                joint_pos=np.asarray(obs.joint_pos, dtype=np.float32),
                gait=self.gait.push(obs.foot_contacts),
            )
        )

    def _log_rerun(self, index: int, obs: Any, decision: Decision, goal: np.ndarray) -> None:
        from sim.rerun_log import RobotSample

        sample = RobotSample(
            tick=index,  # ticks since the run began: episodes restart `t`, the timeline must not
            time=index * self.config.control_dt,
            base_pos=obs.base_pos,
            base_quat=obs.base_quat,
            joint_pos=obs.joint_pos,
            joint_target=decision.action,
            base_lin_vel=obs.base_lin_vel_body,
            base_ang_vel=obs.base_ang_vel_body,
            goal=goal,
            contacts=obs.foot_contacts,
            mode=decision.mode.value,
            latency_ms=float(self.latency_ms),
        )
        self._rerun.log(self.config.robot_id, sample)

    def _record(
        self,
        index: int,
        t: int,
        obs: Any,
        decision: Decision,
        goal: np.ndarray,
        miss: bool,
        lag: float,
    ) -> TickRecord:
        return TickRecord(
            index=index,
            episode=self.episode,
            tick=t,
            mode=decision.mode.value,
            state=obs.state.copy(),
            action=decision.action.copy(),
            goal=goal.copy(),
            plan_seq=decision.plan_seq,
            plan_tick=decision.plan_tick,
            plan_index=decision.plan_index,
            blend=decision.blend,
            plan_action=None if decision.plan_action is None else decision.plan_action.copy(),
            deadline_miss=miss,
            base_lin_vel=np.asarray(obs.base_lin_vel_body, dtype=np.float64).copy(),
            foot_contacts=np.asarray(obs.foot_contacts, dtype=bool).copy(),
            fallen=bool(obs.fallen),
            lag_ms=lag * 1e3,
        )
