"""The multimodality census: its math on known inputs, and the whole census on a synthetic policy
that samples one of two experts' true next actions with a known probability."""

from __future__ import annotations

import numpy as np
import pytest

from sim.env import Go1Env
from sim.evaluation.modes import (
    ModeCensusConfig,
    classify_draws,
    expert_windows,
    plan_distances,
    reference_separation,
    run_census,
    segment_projection,
    summarize,
)
from sim.randomization import Dynamics


def test_distances_projection_and_classes() -> None:
    a, b = np.zeros((2, 3)), np.ones((2, 3))
    plans = np.stack([a, b, 0.5 * (a + b), a + 0.1])
    dist = plan_distances(plans, np.stack([a, b]))
    assert dist.shape == (4, 2)
    np.testing.assert_allclose(dist[0], [0.0, np.sqrt(6)])
    lam = segment_projection(plans, a, b)
    np.testing.assert_allclose(lam, [0.0, 1.0, 0.5, 0.1])
    sep = reference_separation(np.stack([a, b]))
    assert sep == pytest.approx(np.sqrt(6))
    nearest, near = classify_draws(dist, sep, 1.0 / 3.0)
    assert nearest.tolist()[:2] == [0, 1] and near.tolist() == [True, True, False, True]
    s = summarize(nearest, near, ["trot", "pace"], lam)
    assert s["near_share"] == {"trot": 0.5, "pace": 0.25}
    assert s["between_share"] == 0.25
    with pytest.raises(ValueError, match="differ"):
        segment_projection(plans, a, a)


def test_expert_windows_targets_follow_the_history() -> None:
    env = Go1Env()
    windows = expert_windows(env, "trot", np.array([0.5, 0.0, 0.27]), 7, Dynamics(), (0, 20), 8, 4)
    (hist0, target0), (hist20, _) = windows[0], windows[20]
    assert target0.shape == (4, 12) and hist0[0].shape == (8, 30)
    # Tick 0 is the padded stand: all tokens equal; the newest token of tick 20 is a_19.
    assert np.all(hist0[0] == hist0[0][0])
    assert not np.allclose(hist20[1][-1], hist20[1][-2])


class TwoModePolicy:
    """Answers start windows with the pace expert's true plan with probability p, else trot's; at
    other windows with the history's own expert's plan. Looks the answers up by history."""

    history, horizon = 8, 4

    def __init__(self, answers: dict, p_pace: float, seed: int = 0) -> None:
        self.answers, self.p = answers, p_pace
        self.rng = np.random.default_rng(seed)

    def reset(self, seed: int | None = None) -> None: ...

    def __call__(self, states, prev_actions, goals):
        options = self.answers[states.tobytes()]
        if len(options) == 1:
            return options[0]
        return options[1] if self.rng.random() < self.p else options[0]


def test_census_recovers_a_known_mode_share() -> None:
    from sim.evaluation.modes import build_windows

    cfg = ModeCensusConfig(goals=((0.5, 0.0, 0.27),), resets=2, draws=200, mid_ticks=(30,))
    env = Go1Env()
    answers: dict = {}
    for w in build_windows(env, cfg, 8, 4):
        key = w.history[0].tobytes()
        answers[key] = [w.references[e] for e in cfg.experts if e in w.references]
    report = run_census(TwoModePolicy(answers, p_pace=0.3), cfg, env)
    start = report["start"]["summary"]["all"]
    assert start["draws"] == 400
    assert start["near_share"]["pace"] == pytest.approx(0.3, abs=0.07)
    assert start["near_share"]["trot"] == pytest.approx(0.7, abs=0.07)
    assert start["between_share"] == 0.0
    assert 0.2 < start["lambda"]["mean"] < 0.4
    mid = report["mid"]["summary"]
    assert mid["trot"]["near_share"] == 1.0 and mid["pace"]["distance_median"] == 0.0


def test_a_blending_policy_is_between() -> None:
    from sim.evaluation.modes import build_windows

    cfg = ModeCensusConfig(goals=((0.3, 0.0, 0.27),), resets=1, draws=5, mid_ticks=(30,))
    env = Go1Env()
    answers = {}
    for w in build_windows(env, cfg, 8, 4):
        refs = [w.references[e] for e in cfg.experts if e in w.references]
        answers[w.history[0].tobytes()] = [np.mean(refs, axis=0)]
    report = run_census(TwoModePolicy(answers, p_pace=0.0), cfg, env)
    start = report["start"]["summary"]["all"]
    assert start["between_share"] == 1.0
    assert start["lambda"]["mean"] == pytest.approx(0.5, abs=1e-6)
