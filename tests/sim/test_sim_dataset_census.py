"""scripts/dataset_census.py: stops, resumes and expert changes counted from the goals."""

from __future__ import annotations

import numpy as np

from scripts.dataset_census import stop_census

WALK, STOP = (0.5, 0.0, 0.27), (0.0, 0.0, 0.27)


def test_resumes_inside_episodes_and_expert_changes_are_counted() -> None:
    # Episode 0: trot, stop, pace (a change); episode 1: a stand from the start, then trot (a
    # resume, but no walking expert before it); episode 2: walks into a stop and ends in it.
    goals = np.array([WALK] * 3 + [STOP] * 2 + [WALK] * 2 + [STOP] * 2 + [WALK] * 2 + [WALK, STOP])
    ids = np.array([0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 1])
    ends = np.array([7, 11, 13])
    census = stop_census(goals, ids, ends)
    assert census == {"stop_share": 5 / 13, "resumes": 2, "expert_changed": 1}
