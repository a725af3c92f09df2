"""A model-based gait controller on the simulator's true state (FACTS.md, "gait prototype").

Per 50 Hz tick: a phase clock picks stance and swing legs; stance feet sweep backward at the
commanded velocity and yaw rate (with speed and heading feedback); swing feet follow a raised arc
to a Raibert target with a capture-point term; roll, pitch and height errors become per-leg height
offsets; analytic IK gives joint targets. Gravity feed-forward on the stance legs and the velocity
feed-forward are folded into the action, so the action alone reproduces the motion.

A stop goal (vx and yaw rate both zero) makes the expert stand: it decelerates in its gait, finishes
the swings under way and, once all four feet are in stance with the command near zero, holds them
there with the clock stopped. The next non-zero goal restarts the clock at the gait's start phase,
as a fresh start from a stand would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.spaces import CONTROL_DT, is_stop_goal
from sim import constants as consts
from sim.env import TrueState
from sim.experts import kinematics as kin
from sim.experts.base import GoalRange
from sim.experts.gait import GaitSpec, PhaseScheduler, matching_phase
from sim.experts.swing import swing_height, swing_position
from sim.pd import fold_feedforward

_SIGN_X = np.sign(kin.HIP_POS[:, 0])  # (4,) +1 front
_SIGN_Y = np.sign(kin.HIP_POS[:, 1])  # (4,) +1 left
NOMINAL_FEET_XY = kin.HIP_POS[:, :2] + np.stack([np.zeros(4), kin.SIDE * kin.L0], axis=1)  # (4, 2)


@dataclass(frozen=True)
class FeedbackGains:
    """Feedback gains of the model-based controller (units per unit of error)."""

    height: float = 0.5  # m of leg extension per m of height error
    height_i: float = 1.0  # 1/s, integral
    roll: float = 0.25  # m per rad (× sign of the leg's side)
    pitch: float = 0.25  # m per rad (× sign of the leg's end)
    roll_rate: float = 0.02  # m per rad/s
    pitch_rate: float = 0.02  # m per rad/s
    heading: float = 2.0  # rad/s per rad of heading error
    speed: float = 1.0  # extra sweep m/s per m/s of speed error
    speed_i: float = 1.0  # 1/s
    speed_clip: float = 0.3  # m/s, largest sweep correction
    lateral: float = 0.5  # lateral sweep m/s per m/s of lateral drift
    placement_clip: float = 0.05  # m, Raibert + capture-point offset
    velocity_filter: float = 0.15  # low-pass weight per tick for the measured velocity
    max_accel: float = 1.0  # m/s², slew limit on the commanded forward velocity
    max_yaw_accel: float = 2.0  # rad/s², slew limit on the commanded yaw rate

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"`{name}` must be finite and >= 0. Got {value}.")


def _heading_velocity(truth: TrueState) -> np.ndarray:
    """(2,) the base's horizontal velocity in the heading frame (forward, left), m/s."""
    c, s = np.cos(truth.yaw), np.sin(truth.yaw)
    vw = truth.base_lin_vel_world
    return np.array([c * vw[0] + s * vw[1], -s * vw[0] + c * vw[1]])


def _foot_lift(truth: TrueState) -> tuple[np.ndarray, np.ndarray]:
    """(4,) each: every foot's height above the ground (m) and its vertical velocity (m/s)."""
    joint_rate = truth.joint_vel.reshape(4, 3)
    foot_vel_body = np.einsum("lij,lj->li", kin.foot_jacobians(truth.joint_pos), joint_rate)
    foot_vel_body += np.cross(truth.base_ang_vel_body, truth.foot_pos_body)
    lift_rate = truth.base_lin_vel_world[2] + (foot_vel_body @ truth.rotation.T)[:, 2]
    return truth.foot_pos_world[:, 2] - consts.FOOT_RADIUS, lift_rate


STOP_COMMAND = 0.05  # m/s and rad/s: a slewed command this small may come to a stand


class ModelBasedGait:
    """An expert for one gait. Commanded by goal (vx, yaw_rate, height); acts on `TrueState`."""

    def __init__(
        self,
        gait: GaitSpec,
        goal_range: GoalRange,
        gains: FeedbackGains | None = None,
        kp: float = consts.KP_NOMINAL,
        kd: float = consts.KD_NOMINAL,
        mass: float = consts.TOTAL_MASS,
        dt: float = CONTROL_DT,
    ) -> None:
        self.name = gait.name
        self.gait = gait
        self.goal_range = goal_range
        self.gains = gains or FeedbackGains()
        self.kp, self.kd, self.mass, self.dt = kp, kd, mass, dt
        self.clock = PhaseScheduler(gait)
        self._feet_xy = NOMINAL_FEET_XY.copy()  # (4, 2) level-body frame
        self._liftoff_xy = NOMINAL_FEET_XY.copy()
        self._was_stance = np.ones(4, dtype=bool)
        self._q_des_prev: np.ndarray | None = None
        self._v_filt = np.zeros(2)
        self._speed_i = 0.0
        self._height_i = 0.0
        self._yaw_des = 0.0
        self._command: np.ndarray | None = None  # slew-limited (vx, yaw_rate)
        self.standing = False  # holding a stand after a stop goal

    def reset(self, truth: TrueState) -> None:
        self.clock.reset(self.clock.gait.start_phase)
        self._feet_xy = truth.foot_pos_body[:, :2].copy()
        self._liftoff_xy = self._feet_xy.copy()
        self._was_stance = np.ones(4, dtype=bool)
        self._q_des_prev = None
        self._v_filt = np.zeros(2)
        self._speed_i = 0.0
        self._height_i = 0.0
        self._yaw_des = truth.yaw
        self._command = None
        self.standing = False

    def take_over(self, truth: TrueState, in_stride: bool = True) -> None:
        """Continue from the motion `truth` describes, as when another controller hands the robot
        over mid-stride: like `reset`, but the velocity estimate and the slewed command start at the
        robot's own heading-frame velocity and yaw rate, and the gait clock at the phase whose
        planned feet best match the measured ones (`gait.matching_phase`). A plain `reset` would
        slew from zero and brake a walking robot almost to a stand, and restarting the clock at the
        gait's start phase (what `in_stride=False` keeps, for data collected that way) would put
        feet down that are in the air and lift others mid-stance."""
        self.reset(truth)
        self._v_filt = _heading_velocity(truth)
        yaw_rate = float((truth.rotation @ truth.base_ang_vel_body)[2])
        self._command = np.array([self._v_filt[0], yaw_rate])
        if not in_stride:
            return
        # The clock carries on the stride the feet are in, so the legs in the air keep swinging.
        lift, lift_rate = _foot_lift(truth)
        reach = truth.foot_pos_body[:, 0] - NOMINAL_FEET_XY[:, 0]
        phase = matching_phase(self.gait, lift, lift_rate, reach, self._v_filt[0])
        self.clock.reset(phase)
        self._was_stance = self.clock.stance()
        # The plan runs one tick ahead of the feet (each action is the target for the end of its
        # tick); a sweep restarted at the measured feet pushes less at first (a same-gait handover
        # at 0.5 m/s kept 0.03-0.05 m/s less of its speed in its slowest tick, measured).
        self._feet_xy = truth.foot_pos_body[:, :2] - np.array([self._v_filt[0] * self.dt, 0.0])
        self._liftoff_xy = self._feet_xy.copy()

    def _slew(self, vx: float, yaw_rate: float) -> tuple[float, float]:
        """Rate-limit goal steps so that a jump in the goal does not upset the gait."""
        target = np.array([vx, yaw_rate])
        if self._command is None:
            self._command = np.array([0.0, 0.0])
        step = np.array([self.gains.max_accel, self.gains.max_yaw_accel]) * self.dt
        self._command = self._command + np.clip(target - self._command, -step, step)
        return float(self._command[0]), float(self._command[1])

    # ------------------------------------------------------------------ feedback
    def _velocity_commands(self, truth: TrueState, vx_cmd: float, yaw_cmd: float):
        g = self.gains
        v_heading = _heading_velocity(truth)
        self._v_filt += g.velocity_filter * (v_heading - self._v_filt)
        err = vx_cmd - self._v_filt[0]
        self._speed_i = float(np.clip(self._speed_i + g.speed_i * err * self.dt, -0.2, 0.2))
        vx_eff = vx_cmd + float(np.clip(g.speed * err + self._speed_i, -g.speed_clip, g.speed_clip))
        vy_eff = float(np.clip(-g.lateral * self._v_filt[1], -0.2, 0.2))
        self._yaw_des += yaw_cmd * self.dt
        yaw_err = (self._yaw_des - truth.yaw + np.pi) % (2.0 * np.pi) - np.pi
        if abs(yaw_err) > 0.5:  # do not wind up after a large disturbance
            yaw_err = float(np.clip(yaw_err, -0.5, 0.5))
            self._yaw_des = truth.yaw + yaw_err
        yaw_eff = yaw_cmd + float(np.clip(g.heading * yaw_err, -0.5, 0.5))
        return np.array([vx_eff, vy_eff]), yaw_eff, v_heading

    def _leg_extension(self, truth: TrueState, height_cmd: float) -> np.ndarray:
        """(4,) leg extension below the hip (m), with height and attitude feedback."""
        g = self.gains
        h_err = height_cmd - truth.base_pos[2]
        self._height_i = float(np.clip(self._height_i + g.height_i * h_err * self.dt, -0.03, 0.03))
        w = truth.base_ang_vel_body
        attitude = _SIGN_X * (g.pitch * truth.pitch + g.pitch_rate * w[1]) - _SIGN_Y * (
            g.roll * truth.roll + g.roll_rate * w[0]
        )
        ext = height_cmd - consts.FOOT_RADIUS + g.height * h_err + self._height_i + attitude
        return np.clip(ext, 0.15, 0.38)

    # ------------------------------------------------------------------ act
    def act(self, truth: TrueState, goal: np.ndarray) -> np.ndarray:
        vx_goal, yaw_goal, height_cmd = (float(x) for x in goal)
        vx_cmd, yaw_cmd = self._slew(vx_goal, yaw_goal)
        gait, g, dt = self.gait, self.gains, self.dt
        v_eff, yaw_eff, v_meas = self._velocity_commands(truth, vx_cmd, yaw_cmd)
        ext = self._leg_extension(truth, height_cmd)

        stop = bool(is_stop_goal(goal))
        if self.standing and not stop:  # leave the stand as from a fresh start
            self.standing = False
            self.clock.reset(gait.start_phase)
            self._q_des_prev = None
        if not self.standing:
            self.clock.advance(dt)  # targets for the end of this tick
            stance = self.clock.stance()
            slow = abs(vx_cmd) < STOP_COMMAND and abs(yaw_cmd) < STOP_COMMAND
            self.standing = stop and slow and bool(stance.all())
        if self.standing:  # feet stay where they are; only height and attitude feedback act
            v_eff, yaw_eff = np.zeros(2), 0.0
        stance = self.clock.stance() | self.standing
        progress = self.clock.progress()

        feet = self._feet_xy
        # Stance: sweep backward relative to the trunk: −(v + ω × p) dt.
        sweep = v_eff[None, :] + yaw_eff * np.stack([-feet[:, 1], feet[:, 0]], axis=1)
        feet = np.where(stance[:, None], feet - sweep * dt, feet)
        # Swing: from lift-off to the Raibert target with a capture-point term.
        lifted = ~stance & self._was_stance
        self._liftoff_xy = np.where(lifted[:, None], self._feet_xy, self._liftoff_xy)
        v_err = self._v_filt - np.array([vx_cmd, 0.0])
        t_cp = np.sqrt(max(height_cmd, 0.1) / consts.GRAVITY)
        placement = np.clip((gait.raibert_gain + t_cp) * v_err, -g.placement_clip, g.placement_clip)
        nominal = NOMINAL_FEET_XY
        turn = yaw_eff * np.stack([-nominal[:, 1], nominal[:, 0]], axis=1)
        touchdown = nominal + 0.5 * gait.stance_time * (v_eff[None, :] + turn) + placement[None, :]
        swing_xy = swing_position(self._liftoff_xy, touchdown, progress)
        feet = np.where(stance[:, None], feet, swing_xy)
        self._feet_xy = feet
        self._was_stance = stance

        lift = np.where(stance, 0.0, swing_height(progress, gait.step_height))
        targets = np.concatenate([feet, (-ext + lift)[:, None]], axis=1)  # (4, 3) trunk frame
        q_des = kin.leg_ik(targets)  # (4, 3)
        # Velocity feed-forward from the planned motion only: differentiating the feedback terms
        # would amplify measurement noise into a tick-to-tick oscillation.
        planned = targets.copy()
        planned[:, 2] = -(height_cmd - consts.FOOT_RADIUS) + lift
        q_plan = kin.leg_ik(planned)
        qd_des = (
            np.zeros_like(q_des) if self._q_des_prev is None else (q_plan - self._q_des_prev) / dt
        )
        self._q_des_prev = q_plan

        # Gravity feed-forward: the stance feet push the nominal weight down along gravity.
        n_stance = int(stance.sum())
        tau_ff = np.zeros((4, 3))
        if n_stance:
            gravity_body = truth.rotation.T @ np.array([0.0, 0.0, -1.0])
            force = self.mass * consts.GRAVITY / n_stance * gravity_body  # (3,) N, foot on ground
            jac = kin.foot_jacobians(truth.joint_pos)  # (4, 3, 3)
            tau_ff = np.einsum("lij,i->lj", jac, force) * stance[:, None]
        action = fold_feedforward(q_des, qd_des, tau_ff, self.kp, self.kd)
        return action.reshape(12)
