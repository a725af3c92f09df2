"""Swing-foot trajectories: horizontal smooth interpolation and a raised vertical profile."""

from __future__ import annotations

import numpy as np


def smoothstep(s: np.ndarray) -> np.ndarray:
    """Cubic ease 3s² − 2s³ on [0, 1] (zero velocity at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def swing_height(s: np.ndarray, step_height: float) -> np.ndarray:
    """Lift (m) above the stance height at swing progress s: a sine arch, zero at lift-off/touch-down."""
    return step_height * np.sin(np.pi * np.clip(s, 0.0, 1.0))


def swing_height_rate(s: np.ndarray, step_height: float, swing_time: float) -> np.ndarray:
    """d(swing_height)/dt (m/s) at swing progress s for a swing lasting `swing_time` seconds."""
    return step_height * np.pi * np.cos(np.pi * np.clip(s, 0.0, 1.0)) / swing_time


def swing_position(start_xy: np.ndarray, target_xy: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Horizontal foot position (…, 2) at swing progress s (…,), from lift-off to touch-down."""
    w = smoothstep(s)[..., None]
    return start_xy + w * (target_xy - start_xy)
