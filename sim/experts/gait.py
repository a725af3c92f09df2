"""Gait definitions and the phase clock that schedules stance and swing per leg (FR, FL, RR, RL)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.experts.swing import smoothstep, swing_height, swing_height_rate


@dataclass(frozen=True)
class GaitSpec:
    """One gait's timing and foot-placement parameters (FACTS.md, model-based prototype)."""

    name: str
    offsets: tuple[float, float, float, float]  # phase offset per leg, in cycles
    frequency: float  # Hz
    duty: float  # stance share of a cycle
    step_height: float  # m, swing apex above the stance height
    raibert_gain: float  # s, extra foot placement per m/s of velocity error
    # Clock phase at reset. Chosen so the first swing starts at tick 0: a start whose first steps
    # differ clearly from the stand is one a learned policy can reproduce; a start that creeps for
    # several ticks near the stand pose leaves a cloned policy stuck in the stand (issue 4).
    start_phase: float = 0.0

    def __post_init__(self) -> None:
        if len(self.offsets) != 4 or not all(0.0 <= o < 1.0 for o in self.offsets):
            raise ValueError(f"`offsets` must be 4 values in [0, 1). Got {self.offsets}.")
        if not self.frequency > 0.0:
            raise ValueError(f"`frequency` must be > 0. Got {self.frequency}.")
        if not 0.0 < self.duty < 1.0:
            raise ValueError(f"`duty` must be in (0, 1). Got {self.duty}.")
        if not 0.0 <= self.start_phase < 1.0:
            raise ValueError(f"`start_phase` must be in [0, 1). Got {self.start_phase}.")
        if self.step_height < 0.0:
            raise ValueError(f"`step_height` must be >= 0. Got {self.step_height}.")

    @property
    def stance_time(self) -> float:
        return self.duty / self.frequency

    @property
    def swing_time(self) -> float:
        return (1.0 - self.duty) / self.frequency


# start_phase = duty − 0.5: the legs with offset 0.5 begin their swing at the first tick.
TROT = GaitSpec("trot", (0.0, 0.5, 0.5, 0.0), 2.5, 0.6, 0.06, 0.0, start_phase=0.1)
PACE = GaitSpec("pace", (0.0, 0.5, 0.0, 0.5), 3.0, 0.75, 0.08, 0.03, start_phase=0.25)
BOUND = GaitSpec("bound", (0.0, 0.0, 0.5, 0.5), 3.0, 0.75, 0.08, 0.0, start_phase=0.25)
PRONK = GaitSpec("pronk", (0.0, 0.0, 0.0, 0.0), 3.5, 0.8, 0.06, 0.0)
GAITS: dict[str, GaitSpec] = {g.name: g for g in (TROT, PACE, BOUND, PRONK)}


# m: the smallest stride the reach errors are measured in, so that near a stand (no stride to speak
# of) foot placement noise does not outweigh the lifts.
STRIDE_SCALE_MIN = 0.05


def leg_phases(gait: GaitSpec, phase: np.ndarray | float) -> np.ndarray:
    """Each leg's phase in its own cycle at clock phase(s) `phase` (...,): (..., 4); stance below
    `gait.duty`."""
    return (np.asarray(phase, dtype=np.float64)[..., None] + np.array(gait.offsets)) % 1.0


def scheduled_feet(gait: GaitSpec, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each leg's planned motion at clock phases `phase` (...,), arrays (..., 4): its swing lift (m)
    and lift rate (m/s), zero in stance, and where it is along its stride as a fraction of the
    stride, +0.5 at touch-down (forward) to -0.5 at lift-off, as the controller sweeps and swings it."""
    leg = leg_phases(gait, phase)
    swing = leg >= gait.duty
    s = np.clip((leg - gait.duty) / (1.0 - gait.duty), 0.0, 1.0)
    lift = np.where(swing, swing_height(s, gait.step_height), 0.0)
    rate = np.where(swing, swing_height_rate(s, gait.step_height, gait.swing_time), 0.0)
    along = np.where(swing, smoothstep(s) - 0.5, 0.5 - leg / gait.duty)
    return lift, rate, along


def matching_phase(
    gait: GaitSpec,
    lift: np.ndarray,
    lift_rate: np.ndarray,
    reach: np.ndarray,
    speed: float,
    resolution: int = 200,
) -> float:
    """The clock phase whose planned feet best match the feet as measured: each foot's lift above
    the ground (m), its vertical velocity (m/s) and its reach ahead of its nominal stance point (m),
    (4,) each, at forward speed `speed` (m/s). Least squares over `resolution` phases, each error in
    units of the gait's swing apex, peak lift rate and stride. The rate tells a rising foot from a
    falling one at the same height; the reach tells a foot that has just landed from one about to
    lift. Used when an expert takes over a robot mid-stride, so that its clock carries on the
    stride the legs are in instead of restarting it."""
    phases = np.arange(resolution) / resolution
    planned_lift, planned_rate, along = scheduled_feet(gait, phases)  # (resolution, 4) each
    peak_rate = float(swing_height_rate(np.zeros(()), gait.step_height, gait.swing_time))
    stride = speed * gait.stance_time
    cost = (
        ((planned_lift - np.clip(lift, 0.0, None)) / gait.step_height) ** 2
        + ((planned_rate - lift_rate) / peak_rate) ** 2
        + ((stride * along - reach) / max(abs(stride), STRIDE_SCALE_MIN)) ** 2
    )
    return float(phases[np.argmin(cost.sum(axis=1))])


class PhaseScheduler:
    """A phase clock: leg i is in stance while (phase + offset_i) mod 1 < duty.

    `progress` is the fraction done of the current stance or swing, in [0, 1).
    """

    def __init__(self, gait: GaitSpec, phase: float = 0.0) -> None:
        self.gait = gait
        self.phase = phase % 1.0

    def reset(self, phase: float = 0.0) -> None:
        self.phase = phase % 1.0

    def advance(self, dt: float) -> None:
        self.phase = (self.phase + self.gait.frequency * dt) % 1.0

    def leg_phases(self) -> np.ndarray:
        return leg_phases(self.gait, self.phase)  # (4,)

    def stance(self) -> np.ndarray:
        """(4,) bool, legs scheduled in stance."""
        return self.leg_phases() < self.gait.duty

    def progress(self) -> np.ndarray:
        """(4,) fraction of the current stance (stance legs) or swing (swing legs)."""
        p = self.leg_phases()
        duty = self.gait.duty
        return np.where(p < duty, p / duty, (p - duty) / (1.0 - duty))
