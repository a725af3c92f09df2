"""Per-episode dynamics randomization: gains, payload, friction, joint damping, armature, joint
friction loss, contact softness, base-velocity kicks, sensor noise, and (for data collection)
noise on the applied joint targets.

Joint and contact parameters are scales of the MJCF's own values, so the same draw perturbs any Go1
description (`diffuseloco eval --model MJCF`) around its nominal robot.

The policy never sees these values; the dataset records them per episode for analysis only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Dynamics:
    """One episode's physical parameters. `nominal()` is the unperturbed robot."""

    kp_scale: float = 1.0  # × nominal kp
    kd_scale: float = 1.0  # × nominal kd
    payload: float = 0.0  # kg added to the trunk
    friction: float = 0.8  # foot sliding friction coefficient
    joint_damping_scale: float = 1.0  # × the MJCF's passive joint damping
    armature_scale: float = 1.0  # × the MJCF's joint armature (reflected rotor inertia)
    frictionloss_scale: float = 1.0  # × the MJCF's joint dry friction
    contact_timeconst_scale: float = 1.0  # × the feet's contact time constant (softer ground)
    kick_interval: float = 0.0  # s between base-velocity kicks; 0 disables them
    kick_speed: float = 0.0  # m/s, largest horizontal velocity change of one kick
    noise_joint_pos: float = 0.0  # rad, std of the measured joint positions
    noise_joint_vel: float = 0.0  # rad/s
    noise_gravity: float = 0.0  # unit, projected gravity
    noise_gyro: float = 0.0  # rad/s
    # rad, stationary std of a time-correlated perturbation added to the joint targets the plant
    # receives (not to the recorded action): the expert then acts from states off its own
    # trajectory, so the data shows how it recovers (noise injection, as in DART).
    action_noise_std: float = 0.0

    def __post_init__(self) -> None:
        for field in (
            "kp_scale",
            "kd_scale",
            "friction",
            "joint_damping_scale",
            "armature_scale",
            "contact_timeconst_scale",
        ):
            value = getattr(self, field)
            if not value > 0.0:
                raise ValueError(f"`{field}` must be > 0. Got {value}.")
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"`{field.name}` must be finite and >= 0. Got {value}.")

    @classmethod
    def nominal(cls) -> Dynamics:
        return cls()

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def to_array(self) -> np.ndarray:
        """(D,) float32 in `field_names()` order."""
        return np.array([getattr(self, n) for n in self.field_names()], dtype=np.float32)

    def replace(self, **changes: float) -> Dynamics:
        return dataclasses.replace(self, **changes)

    def with_description_values(self) -> Dynamics:
        """The same draw with the joint and contact scales at 1: the MJCF's own values as given
        (evaluating another robot description tests that description, not a perturbed one)."""
        return self.replace(**dict.fromkeys(DESCRIPTION_OWNED, 1.0))


# The scales another robot description keeps at 1 (`Dynamics.with_description_values`).
DESCRIPTION_OWNED = (
    "joint_damping_scale",
    "armature_scale",
    "frictionloss_scale",
    "contact_timeconst_scale",
)


def nominal() -> Dynamics:
    """The unperturbed robot (no noise, no kicks)."""
    return Dynamics.nominal()


@dataclass(frozen=True)
class DynamicsRanges:
    """Uniform sampling ranges (lo, hi) for `sample_dynamics`."""

    gain_scale: tuple[float, float] = (0.8, 1.2)
    payload: tuple[float, float] = (0.0, 1.5)
    friction: tuple[float, float] = (0.4, 1.2)
    # Go1 passive joint damping is reported from ~0.1 to ~2 N·m·s/rad across descriptions
    # (Menagerie 0.6 thigh/calf, 1.0 hip; other URDF/MJCF ports up to 2.0): × 0.5–3.5 covers them.
    joint_damping_scale: tuple[float, float] = (0.5, 3.5)
    # Reflected rotor inertia, I_rotor × gear²: ≈ 0.01 (hip/thigh, gear 9.1) to ≈ 0.025 kg·m²
    # (calf, gear 13.8 on the Go1 knee); × 0.5–2 of the MJCF's 0.01 spans most of it (the bound and
    # pronk experts fall at × 3).
    armature_scale: tuple[float, float] = (0.5, 2.0)
    frictionloss_scale: tuple[float, float] = (0.0, 2.0)  # 0–0.4 N·m of dry joint friction
    # Foot contact time constant 0.02 s (MuJoCo default, ~0.5 mm sink standing) to 0.08 s
    # (~23 mm, soft ground); measured on the home stand with sim/assets/go1.xml.
    contact_timeconst_scale: tuple[float, float] = (1.0, 4.0)
    kick_probability: float = 0.5  # share of episodes with kicks
    kick_interval: tuple[float, float] = (2.0, 4.0)
    kick_speed: tuple[float, float] = (0.1, 0.3)
    noise_joint_pos: float = 0.005
    noise_joint_vel: float = 0.1
    noise_gravity: float = 0.02
    noise_gyro: float = 0.05
    # Share of episodes whose joint targets get `action_noise_std` noise; 0 (the default, and the
    # evaluation's) draws nothing, so datasets collected without it keep their random streams.
    action_noise_probability: float = 0.0
    action_noise_std: tuple[float, float] = (0.02, 0.08)

    def __post_init__(self) -> None:
        for name in (
            "gain_scale",
            "payload",
            "friction",
            "joint_damping_scale",
            "armature_scale",
            "frictionloss_scale",
            "contact_timeconst_scale",
            "kick_interval",
            "kick_speed",
            "action_noise_std",
        ):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"`{name}` must be (lo, hi) with lo <= hi. Got {(lo, hi)}.")
        if not 0.0 <= self.kick_probability <= 1.0:
            raise ValueError(f"`kick_probability` must be in [0, 1]. Got {self.kick_probability}.")
        if not 0.0 <= self.action_noise_probability <= 1.0:
            raise ValueError(
                "`action_noise_probability` must be in [0, 1]. "
                f"Got {self.action_noise_probability}."
            )


def sample_dynamics(rng: np.random.Generator, ranges: DynamicsRanges | None = None) -> Dynamics:
    """Draw one episode's dynamics; reproducible for a given generator state."""
    r = ranges or DynamicsRanges()
    kicks = rng.random() < r.kick_probability
    action_noise = 0.0
    if r.action_noise_probability > 0.0 and rng.random() < r.action_noise_probability:
        action_noise = float(rng.uniform(*r.action_noise_std))
    return Dynamics(
        kp_scale=float(rng.uniform(*r.gain_scale)),
        kd_scale=float(rng.uniform(*r.gain_scale)),
        payload=float(rng.uniform(*r.payload)),
        friction=float(rng.uniform(*r.friction)),
        joint_damping_scale=float(rng.uniform(*r.joint_damping_scale)),
        armature_scale=float(rng.uniform(*r.armature_scale)),
        frictionloss_scale=float(rng.uniform(*r.frictionloss_scale)),
        contact_timeconst_scale=float(rng.uniform(*r.contact_timeconst_scale)),
        kick_interval=float(rng.uniform(*r.kick_interval)) if kicks else 0.0,
        kick_speed=float(rng.uniform(*r.kick_speed)) if kicks else 0.0,
        noise_joint_pos=r.noise_joint_pos,
        noise_joint_vel=r.noise_joint_vel,
        noise_gravity=r.noise_gravity,
        noise_gyro=r.noise_gyro,
        action_noise_std=action_noise,
    )


ACTION_NOISE_TIME_CONSTANT = 0.1  # s: a few control ticks, slower than the PD loop can reject


def ou_noise_step(
    prev: np.ndarray, std: float, decay: float, rng: np.random.Generator
) -> np.ndarray:
    """One step of an Ornstein-Uhlenbeck process with stationary std `std` and per-step
    autocorrelation `decay` (= exp(-dt / tau)): decay * prev + std * sqrt(1 - decay^2) * N(0, 1)."""
    if not 0.0 <= decay < 1.0:
        raise ValueError(f"`decay` must lie in [0, 1). Got {decay}.")
    return decay * prev + std * np.sqrt(1.0 - decay * decay) * rng.standard_normal(prev.shape)
