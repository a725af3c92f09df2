"""scripts/gait_commitment.py: the gait of a trial's early windows against its dominant gait."""

from __future__ import annotations

import numpy as np

from scripts.gait_commitment import commitment, early_gaits
from sim.evaluation.metrics import classify_gait

DT = 0.02


def _contacts(pattern: list[list[bool]], ticks: int) -> np.ndarray:
    """A contact sequence (ticks, 4) repeating `pattern`, one row per 5 ticks."""
    rows = [pattern[(i // 5) % len(pattern)] for i in range(ticks)]
    return np.array(rows, dtype=bool)


TROT = [[True, False, False, True], [False, True, True, False]]  # FR+RL, then FL+RR
PACE = [[True, False, True, False], [False, True, False, True]]  # FR+RR, then FL+RL


def test_early_windows_follow_the_feet() -> None:
    assert classify_gait(_contacts(TROT, 50)) == "trot"
    assert classify_gait(_contacts(PACE, 50)) == "pace"
    contacts = np.concatenate([_contacts(PACE, 75), _contacts(TROT, 225)])
    time = DT * np.arange(1, len(contacts) + 1)
    gaits = early_gaits(time, contacts)
    assert len(gaits) == 5  # 1-s windows starting at 0, 0.5, 1, 1.5, 2 s
    assert gaits[0] == "pace" and gaits[-1] == "trot"


def test_commitment_counts_trials_that_changed_gait_early() -> None:
    trials = [
        {"early": ["trot"] * 5, "dominant": "trot"},
        {"early": ["pace"] * 5, "dominant": "pace"},
        {"early": ["pronk", "pronk", "pace", "pace", "pace"], "dominant": "pace"},
    ]
    summary = commitment(trials)
    assert summary["settled_from_the_start"] == 2
    assert summary["dominant"] == {"trot": 1, "pace": 2}
    assert summary["early_other_gaits_by_dominant"] == {
        "trot": {"none": 1},
        "pace": {"none": 1, "pronk": 1},
    }
