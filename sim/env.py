"""The simulated Go1: MuJoCo physics at 500 Hz, the PD law every substep, one action per 50 Hz tick.

    env = Go1Env(EnvConfig())
    obs = env.reset(seed=0, dynamics=None)     # stands up and settles, then tick 0
    obs = env.step(STAND_ACTION)               # (12,) absolute joint targets, rad

`Observation.state` is what the robot measures (proprioception, with sensor noise when configured);
the other fields are simulator truth for evaluation. `Go1Env.truth()` gives experts the true state.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from protocol.spaces import ACTION_DIM, CONTROL_DT, SIM_DT, STATE_DIM
from sim import constants as consts
from sim.pd import interpolated_targets, pd_torque
from sim.randomization import ACTION_NOISE_TIME_CONSTANT, Dynamics, ou_noise_step

STAND_ACTION: np.ndarray = np.array(consts.HOME_POSE, dtype=np.float64)
STAND_ACTION.setflags(write=False)

FALL_HEIGHT = 0.15  # m, trunk below this is a fall
FALL_TILT = 1.0  # rad, |roll| or |pitch| above this is a fall


@dataclass(frozen=True)
class EnvConfig:
    """Simulator settings. Gains are the nominal ones; `Dynamics` scales them per episode."""

    model_path: str = str(consts.MODEL_XML)
    control_dt: float = CONTROL_DT  # s
    sim_dt: float = SIM_DT  # s
    kp: float = consts.KP_NOMINAL  # N·m/rad
    kd: float = consts.KD_NOMINAL  # N·m·s/rad
    settle_time: float = 0.5  # s of standing on STAND_ACTION before tick 0
    sensor_noise: bool = True  # apply the dynamics' noise levels to `state`
    interpolate_targets: bool = True  # linear target ramp across the substeps of a tick

    def __post_init__(self) -> None:
        if not Path(self.model_path).is_file():
            raise ValueError(f"`model_path` must be an MJCF file. Got {self.model_path!r}.")
        if not self.sim_dt > 0.0:
            raise ValueError(f"`sim_dt` must be > 0. Got {self.sim_dt}.")
        ratio = self.control_dt / self.sim_dt
        if self.control_dt <= 0.0 or abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"`control_dt` must be a positive multiple of `sim_dt` ({self.sim_dt}). "
                f"Got {self.control_dt}."
            )
        for name in ("kp", "kd"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"`{name}` must be > 0. Got {getattr(self, name)}.")
        if self.settle_time < 0.0:
            raise ValueError(f"`settle_time` must be >= 0. Got {self.settle_time}.")

    @property
    def is_project_description(self) -> bool:
        """True for the project's own Go1 MJCF, the one the data's randomization scales."""
        return Path(self.model_path).resolve() == consts.MODEL_XML.resolve()

    @property
    def substeps(self) -> int:
        return round(self.control_dt / self.sim_dt)


@dataclass
class Observation:
    """What one tick yields. Only `state` is available to a policy."""

    state: np.ndarray  # (30,) float32, see protocol.spaces.STATE_LAYOUT
    base_lin_vel_body: np.ndarray  # (3,) m/s, true
    base_ang_vel_body: np.ndarray  # (3,) rad/s, true
    base_height: float  # m
    roll_pitch: np.ndarray  # (2,) rad
    foot_contacts: np.ndarray  # (4,) bool, FR FL RR RL
    fallen: bool
    tick: int
    time: float  # s since tick 0
    # True pose, for drawing the robot (telemetry), never for a policy.
    base_pos: np.ndarray  # (3,) world, m
    base_quat: np.ndarray  # (4,) wxyz, world_from_body
    joint_pos: np.ndarray  # (12,) rad, without sensor noise


@dataclass
class TrueState:
    """Simulator truth an expert may use (copies)."""

    qpos: np.ndarray  # (19,)
    qvel: np.ndarray  # (18,)
    base_pos: np.ndarray  # (3,) world, m
    rotation: np.ndarray  # (3, 3) world_from_body
    roll: float
    pitch: float
    yaw: float
    base_lin_vel_world: np.ndarray  # (3,)
    base_lin_vel_body: np.ndarray  # (3,)
    base_ang_vel_body: np.ndarray  # (3,)
    joint_pos: np.ndarray  # (12,)
    joint_vel: np.ndarray  # (12,)
    foot_pos_world: np.ndarray  # (4, 3)
    foot_pos_body: np.ndarray  # (4, 3), relative to the trunk origin in the trunk frame
    foot_contacts: np.ndarray  # (4,) bool


def rpy_from_rotation(rot: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (ZYX) of a world_from_body rotation matrix."""
    roll = float(np.arctan2(rot[2, 1], rot[2, 2]))
    pitch = float(-np.arcsin(np.clip(rot[2, 0], -1.0, 1.0)))
    yaw = float(np.arctan2(rot[1, 0], rot[0, 0]))
    return roll, pitch, yaw


class Go1Env:
    """The simulated robot. Not thread-safe; one instance per process or thread."""

    def __init__(self, config: EnvConfig | None = None) -> None:
        self.config = config or EnvConfig()
        self.model = mujoco.MjModel.from_xml_path(self.config.model_path)
        self.model.opt.timestep = self.config.sim_dt
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qpos_idx = np.array([m.joint(n).qposadr[0] for n in consts.JOINT_MJCF_NAMES])
        self._qvel_idx = np.array([m.joint(n).dofadr[0] for n in consts.JOINT_MJCF_NAMES])
        self._act_idx = np.array([m.actuator(n).id for n in consts.ACTUATOR_NAMES])
        self._trunk = m.body(consts.TRUNK_BODY).id
        self._root_qpos = m.joint("root").qposadr[0]
        self._root_qvel = m.joint("root").dofadr[0]
        self._foot_sites = np.array([m.site(n).id for n in consts.FOOT_SITES])
        self._foot_geoms = np.array([m.geom(n).id for n in consts.FOOT_GEOMS])
        self._floor = m.geom(consts.FLOOR_GEOM).id
        fall_bodies = {m.body(n).id for n in consts.FALL_BODIES}
        self._fall_geom_mask = np.isin(m.geom_bodyid, list(fall_bodies))
        self._torque_limit = np.array(consts.TORQUE_LIMITS)
        # Nominal model values that per-episode dynamics perturb.
        self._nominal_mass = float(m.body_mass[self._trunk])
        self._nominal_inertia = m.body_inertia[self._trunk].copy()
        self._leg_dofs = self._qvel_idx
        self._nominal_damping = m.dof_damping[self._leg_dofs].copy()
        self._nominal_armature = m.dof_armature[self._leg_dofs].copy()
        self._nominal_frictionloss = m.dof_frictionloss[self._leg_dofs].copy()
        self._nominal_foot_timeconst = m.geom_solref[self._foot_geoms, 0].copy()
        self._home_key = m.key("home").id
        self.dynamics = Dynamics.nominal()
        self.kp = self.config.kp
        self.kd = self.config.kd
        self._rng = np.random.default_rng(0)
        self._prev_action = STAND_ACTION.copy()
        self.last_torque = np.zeros(ACTION_DIM)
        self.peak_torque = np.zeros(ACTION_DIM)
        self.tick = 0
        self._next_kick_tick = -1
        self._action_noise = np.zeros(ACTION_DIM)
        # Per-tick autocorrelation of the target noise: fixed by the control period.
        self._action_noise_decay = float(
            np.exp(-self.config.control_dt / ACTION_NOISE_TIME_CONSTANT)
        )

    # ----------------------------------------------------------------- episode
    def reset(self, seed: int | None = None, dynamics: Dynamics | None = None) -> Observation:
        """Apply `dynamics` (nominal if None), stand up on STAND_ACTION, settle, and measure tick 0.

        On another description the draw's joint and contact scales are set to 1: that MJCF's own
        values are what is being tested, and scaling them again would go past anything either
        description was drawn from. `self.dynamics` is what was applied."""
        self._rng = np.random.default_rng(seed)
        dynamics = dynamics or Dynamics.nominal()
        if not self.config.is_project_description:
            dynamics = dynamics.with_description_values()
        self._apply_dynamics(dynamics)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._home_key)
        # Start with the feet just above the floor: FK of the home pose puts them 0.288 m below.
        self.data.qpos[self._root_qpos + 2] = 0.29
        mujoco.mj_forward(self.model, self.data)
        self._prev_action = STAND_ACTION.copy()
        settle_ticks = round(self.config.settle_time / self.config.control_dt)
        for _ in range(settle_ticks):
            self._advance(STAND_ACTION)
        self.tick = 0
        d = self.dynamics
        self._next_kick_tick = self._draw_kick_tick(0) if d.kick_interval > 0 else -1
        # Drawn only when enabled, so episodes without it keep the random stream they had.
        self._action_noise = (
            d.action_noise_std * self._rng.standard_normal(ACTION_DIM)
            if d.action_noise_std > 0
            else np.zeros(ACTION_DIM)
        )
        return self._observe()

    def step(self, action: np.ndarray) -> Observation:
        """Apply one action (12,) absolute targets for one control period and measure the next tick."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_DIM,) or not np.all(np.isfinite(action)):
            raise ValueError(f"`action` must be finite with shape ({ACTION_DIM},). Got {action!r}.")
        if self.tick == self._next_kick_tick:
            self._kick()
            self._next_kick_tick = self._draw_kick_tick(self.tick)
        if self.dynamics.action_noise_std > 0:
            self._action_noise = ou_noise_step(
                self._action_noise,
                self.dynamics.action_noise_std,
                self._action_noise_decay,
                self._rng,
            )
            action = action + self._action_noise
        self._advance(action)
        self.tick += 1
        return self._observe()

    @property
    def previous_action(self) -> np.ndarray:
        """The action applied during the last tick (STAND_ACTION before tick 0)."""
        return self._prev_action.copy()

    # ----------------------------------------------------------------- internals
    def _apply_dynamics(self, dynamics: Dynamics) -> None:
        self.dynamics = dynamics
        m = self.model
        self.kp = self.config.kp * dynamics.kp_scale
        self.kd = self.config.kd * dynamics.kd_scale
        mass = self._nominal_mass + dynamics.payload
        m.body_mass[self._trunk] = mass
        m.body_inertia[self._trunk] = self._nominal_inertia * (mass / self._nominal_mass)
        m.geom_friction[self._foot_geoms, 0] = dynamics.friction
        m.dof_damping[self._leg_dofs] = self._nominal_damping * dynamics.joint_damping_scale
        m.dof_armature[self._leg_dofs] = self._nominal_armature * dynamics.armature_scale
        m.dof_frictionloss[self._leg_dofs] = (
            self._nominal_frictionloss * dynamics.frictionloss_scale
        )
        # The feet have contact priority, so their solref alone sets the foot-floor contact.
        m.geom_solref[self._foot_geoms, 0] = (
            self._nominal_foot_timeconst * dynamics.contact_timeconst_scale
        )
        mujoco.mj_setConst(m, self.data)

    def _advance(self, action: np.ndarray) -> None:
        m, d = self.model, self.data
        n = self.config.substeps
        if self.config.interpolate_targets:
            targets = interpolated_targets(self._prev_action, action, n)
        else:
            targets = np.broadcast_to(action, (n, ACTION_DIM))
        peak = np.zeros(ACTION_DIM)
        for target in targets:
            q = d.qpos[self._qpos_idx]
            qd = d.qvel[self._qvel_idx]
            tau = pd_torque(q, qd, target, self.kp, self.kd, self._torque_limit)
            d.ctrl[self._act_idx] = tau
            np.maximum(peak, np.abs(tau), out=peak)
            mujoco.mj_step(m, d)
        self.last_torque = tau
        self.peak_torque = peak
        self._prev_action = action.copy()

    def _draw_kick_tick(self, now: int) -> int:
        interval = self.dynamics.kick_interval / self.config.control_dt
        return now + max(1, round(interval * self._rng.uniform(0.75, 1.25)))

    def _kick(self) -> None:
        angle = self._rng.uniform(0.0, 2.0 * np.pi)
        speed = self._rng.uniform(0.5, 1.0) * self.dynamics.kick_speed
        self.data.qvel[self._root_qvel : self._root_qvel + 2] += speed * np.array(
            [np.cos(angle), np.sin(angle)]
        )

    def _contacts(self) -> tuple[np.ndarray, bool]:
        d = self.data
        feet = np.zeros(4, dtype=bool)
        body_on_floor = False
        if d.ncon:
            geoms = d.contact.geom[: d.ncon]  # (ncon, 2)
            other = np.where(geoms[:, 0] == self._floor, geoms[:, 1], geoms[:, 0])
            on_floor = (geoms == self._floor).any(axis=1)
            other = other[on_floor]
            feet = np.isin(self._foot_geoms, other)
            body_on_floor = bool(self._fall_geom_mask[other].any())
        return feet, body_on_floor

    def truth(self) -> TrueState:
        """The true simulator state (copies)."""
        d = self.data
        rot = d.xmat[self._trunk].reshape(3, 3).copy()
        roll, pitch, yaw = rpy_from_rotation(rot)
        base_pos = d.qpos[self._root_qpos : self._root_qpos + 3].copy()
        v_world = d.qvel[self._root_qvel : self._root_qvel + 3].copy()
        feet_world = d.site_xpos[self._foot_sites].copy()
        feet, _ = self._contacts()
        return TrueState(
            qpos=d.qpos.copy(),
            qvel=d.qvel.copy(),
            base_pos=base_pos,
            rotation=rot,
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            base_lin_vel_world=v_world,
            base_lin_vel_body=rot.T @ v_world,
            base_ang_vel_body=d.qvel[self._root_qvel + 3 : self._root_qvel + 6].copy(),
            joint_pos=d.qpos[self._qpos_idx].copy(),
            joint_vel=d.qvel[self._qvel_idx].copy(),
            foot_pos_world=feet_world,
            foot_pos_body=(feet_world - base_pos) @ rot,
            foot_contacts=feet,
        )

    def _observe(self) -> Observation:
        d = self.data
        rot = d.xmat[self._trunk].reshape(3, 3)
        roll, pitch, _ = rpy_from_rotation(rot)
        q = d.qpos[self._qpos_idx]
        qd = d.qvel[self._qvel_idx]
        gravity = -rot[2, :]  # R^T @ (0, 0, -1)
        gyro = d.qvel[self._root_qvel + 3 : self._root_qvel + 6]
        state = np.concatenate([q, qd, gravity, gyro])
        dyn = self.dynamics
        if self.config.sensor_noise:
            std = np.concatenate(
                [
                    np.full(12, dyn.noise_joint_pos),
                    np.full(12, dyn.noise_joint_vel),
                    np.full(3, dyn.noise_gravity),
                    np.full(3, dyn.noise_gyro),
                ]
            )
            if std.any():
                state = state + std * self._rng.standard_normal(STATE_DIM)
        height = float(d.qpos[self._root_qpos + 2])
        feet, body_on_floor = self._contacts()
        fallen = (
            height < FALL_HEIGHT or abs(roll) > FALL_TILT or abs(pitch) > FALL_TILT or body_on_floor
        )
        v_world = d.qvel[self._root_qvel : self._root_qvel + 3]
        return Observation(
            state=state.astype(np.float32),
            base_lin_vel_body=(rot.T @ v_world).astype(np.float64),
            base_ang_vel_body=gyro.copy(),
            base_height=height,
            roll_pitch=np.array([roll, pitch]),
            foot_contacts=feet,
            fallen=bool(fallen),
            tick=self.tick,
            time=self.tick * self.config.control_dt,
            base_pos=d.qpos[self._root_qpos : self._root_qpos + 3].copy(),
            base_quat=d.qpos[self._root_qpos + 3 : self._root_qpos + 7].copy(),
            joint_pos=q.copy(),
        )
