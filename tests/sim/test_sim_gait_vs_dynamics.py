"""scripts/gait_vs_dynamics.py: does the dynamics draw predict a trial's gait?"""

from __future__ import annotations

import numpy as np

from scripts.gait_vs_dynamics import contrast, gait_dynamics


def _run(trials: list[tuple[str, float]], vx: float = 0.5, model: str | None = None) -> dict:
    per_trial = [
        {"gait_share": {gait: 1.0}, "dynamics": {"friction": f, "kp_scale": 1.0}}
        for gait, f in trials
    ]
    goal = {"vx": vx, "yaw_rate": 0.0, "height": 0.27}
    return {"model": model, "results": [{"name": "g", "goal": goal, "per_trial": per_trial}]}


def test_a_gait_that_follows_a_parameter_shows_a_large_difference_and_a_small_p() -> None:
    rng = np.random.default_rng(0)
    trials = [("pace", 1.0 + rng.normal(0, 0.1)) for _ in range(30)]
    trials += [("trot", 0.6 + rng.normal(0, 0.1)) for _ in range(30)]
    by_gait = gait_dynamics([_run(trials)], ("pace", "trot"))
    (friction,) = contrast(by_gait["pace"], by_gait["trot"])  # kp_scale never varies: dropped
    assert friction.parameter == "friction"
    assert friction.d > 1.5 and friction.p < 0.01


def test_a_gait_drawn_independently_of_the_parameter_shows_none() -> None:
    rng = np.random.default_rng(1)
    trials = [(("pace", "trot")[i % 2], float(rng.uniform(0.4, 1.2))) for i in range(200)]
    by_gait = gait_dynamics([_run(trials)], ("pace", "trot"))
    (friction,) = contrast(by_gait["pace"], by_gait["trot"])
    assert abs(friction.d) < 0.3 and friction.p > 0.05


def test_only_forward_goals_of_the_go1_description_count() -> None:
    trials = [("pace", 1.0), ("trot", 0.5), ("bound", 0.7)]
    runs = [_run(trials), _run(trials, vx=0.0), _run(trials, model="other.xml")]
    by_gait = gait_dynamics(runs, ("pace", "trot"))
    assert [len(by_gait["pace"]), len(by_gait["trot"])] == [1, 1]
