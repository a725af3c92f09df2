"""Per-episode dynamics randomization: gains, payload, friction, base-velocity kicks, sensor noise.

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
    kick_interval: float = 0.0  # s between base-velocity kicks; 0 disables them
    kick_speed: float = 0.0  # m/s, largest horizontal velocity change of one kick
    noise_joint_pos: float = 0.0  # rad, std of the measured joint positions
    noise_joint_vel: float = 0.0  # rad/s
    noise_gravity: float = 0.0  # unit, projected gravity
    noise_gyro: float = 0.0  # rad/s

    def __post_init__(self) -> None:
        for field in ("kp_scale", "kd_scale", "friction"):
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


def nominal() -> Dynamics:
    """The unperturbed robot (no noise, no kicks)."""
    return Dynamics.nominal()


@dataclass(frozen=True)
class DynamicsRanges:
    """Uniform sampling ranges (lo, hi) for `sample_dynamics`."""

    gain_scale: tuple[float, float] = (0.8, 1.2)
    payload: tuple[float, float] = (0.0, 1.5)
    friction: tuple[float, float] = (0.4, 1.2)
    kick_probability: float = 0.5  # share of episodes with kicks
    kick_interval: tuple[float, float] = (2.0, 4.0)
    kick_speed: tuple[float, float] = (0.1, 0.3)
    noise_joint_pos: float = 0.005
    noise_joint_vel: float = 0.1
    noise_gravity: float = 0.02
    noise_gyro: float = 0.05

    def __post_init__(self) -> None:
        for name in ("gain_scale", "payload", "friction", "kick_interval", "kick_speed"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"`{name}` must be (lo, hi) with lo <= hi. Got {(lo, hi)}.")
        if not 0.0 <= self.kick_probability <= 1.0:
            raise ValueError(f"`kick_probability` must be in [0, 1]. Got {self.kick_probability}.")


def sample_dynamics(rng: np.random.Generator, ranges: DynamicsRanges | None = None) -> Dynamics:
    """Draw one episode's dynamics; reproducible for a given generator state."""
    r = ranges or DynamicsRanges()
    kicks = rng.random() < r.kick_probability
    return Dynamics(
        kp_scale=float(rng.uniform(*r.gain_scale)),
        kd_scale=float(rng.uniform(*r.gain_scale)),
        payload=float(rng.uniform(*r.payload)),
        friction=float(rng.uniform(*r.friction)),
        kick_interval=float(rng.uniform(*r.kick_interval)) if kicks else 0.0,
        kick_speed=float(rng.uniform(*r.kick_speed)) if kicks else 0.0,
        noise_joint_pos=r.noise_joint_pos,
        noise_joint_vel=r.noise_joint_vel,
        noise_gravity=r.noise_gravity,
        noise_gyro=r.noise_gyro,
    )
