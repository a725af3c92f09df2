"""Expert gait controllers, registered by name: `EXPERTS["trot"]()` builds a fresh expert."""

from __future__ import annotations

from collections.abc import Callable

from sim.experts.base import Expert, GoalRange
from sim.experts.controller import FeedbackGains, ModelBasedGait
from sim.experts.gait import BOUND, GAITS, PACE, PRONK, TROT, GaitSpec, PhaseScheduler

# Stable goal ranges per gait (vx m/s, yaw_rate rad/s, height m). Trot and pace both cover the
# walking range (forward 0.3–0.7 m/s, ±0.3 rad/s turns): the multimodality the paper is about.
GOAL_RANGES: dict[str, GoalRange] = {
    "trot": GoalRange(vx=(0.0, 0.8), yaw_rate=(-0.5, 0.5), height=(0.25, 0.30)),
    "pace": GoalRange(vx=(0.1, 0.8), yaw_rate=(-0.4, 0.4), height=(0.25, 0.30)),
    "bound": GoalRange(vx=(0.2, 0.65), yaw_rate=(-0.25, 0.25), height=(0.25, 0.30)),
    "pronk": GoalRange(vx=(0.0, 0.6), yaw_rate=(-0.3, 0.3), height=(0.25, 0.30)),
}


def _factory(spec: GaitSpec) -> Callable[[], Expert]:
    def build() -> Expert:
        return ModelBasedGait(spec, GOAL_RANGES[spec.name])

    return build


EXPERTS: dict[str, Callable[[], Expert]] = {name: _factory(spec) for name, spec in GAITS.items()}

__all__ = [
    "BOUND",
    "EXPERTS",
    "GAITS",
    "GOAL_RANGES",
    "PACE",
    "PRONK",
    "TROT",
    "Expert",
    "FeedbackGains",
    "GaitSpec",
    "GoalRange",
    "ModelBasedGait",
    "PhaseScheduler",
]
