"""One row of the dataset table in docs/results.md: transitions, episodes, per expert, stops, resumes, falls.

    .venv/bin/python scripts/dataset_census.py data/go1_walk_instride.zarr

Stops are the ticks with a stop goal (vx = yaw rate = 0); a resume is the first tick of a moving
goal after a stop inside an episode, and the expert changed at it when the tick before the stop
was another expert's. Falls and the fingerprint are the collection summary's.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from protocol.spaces import is_stop_goal
from sim.dataset import LocomotionDataset


def stop_census(goals: np.ndarray, expert_ids: np.ndarray, episode_ends: np.ndarray) -> dict:
    """Stop share of the ticks, resumes after a stop inside an episode, and how many of them
    resumed under another expert than the one that walked into the stop."""
    stop = is_stop_goal(goals)
    episode = np.searchsorted(episode_ends, np.arange(len(goals)), side="right")
    resumes = [i for i in np.flatnonzero(stop[:-1] & ~stop[1:]) + 1 if episode[i] == episode[i - 1]]
    changed = 0
    for i in resumes:
        before = i - 1
        while before > 0 and stop[before] and episode[before - 1] == episode[i]:
            before -= 1
        changed += bool(not stop[before] and expert_ids[before] != expert_ids[i])
    return {"stop_share": float(stop.mean()), "resumes": len(resumes), "expert_changed": changed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    args = parser.parse_args()
    ds = LocomotionDataset(args.data)
    ids = ds.array("expert_id")
    names = list(ds.attrs["expert_names"])
    row = {
        "transitions": int(len(ids)),
        "episodes": int(ds.n_episodes),
        "per_expert": {n: int((ids == i).sum()) for i, n in enumerate(names)},
        "history_only": int((ids < 0).sum()),
        **stop_census(ds.array("goal"), ids, np.asarray(ds.episode_ends)),
    }
    summary = json.loads(Path(f"{args.data}.summary.json").read_text())
    row["falls"] = {n: s["falls"] for n, s in summary["per_expert"].items()}
    row["fingerprint"] = summary["fingerprint"]
    print(json.dumps(row, indent=2))


if __name__ == "__main__":
    main()
