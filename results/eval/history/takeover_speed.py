"""Forward speed around the expert's takeover in a handover dataset, against the experts' own starts.

    .venv/bin/python results/eval/history/takeover_speed.py DATA

For the handed-over episodes whose first goal is a walk (vx > 0.25 m/s), binned by how many ticks the
policy drove: the mean measured forward speed on the policy's last tick and 5, 15, 25 and 50 ticks
after the expert took over. For the other episodes (the expert from the stand): 10, 25, 50 and 90
ticks after the start. Found go1_walk_handover's experts braking the robot after taking over.
"""

import argparse

import numpy as np

from sim.dataset import HISTORY_ONLY_ID, LocomotionDataset

AFTER = (5, 15, 25, 50)
FROM_STAND = (10, 25, 50, 90)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    args = parser.parse_args()
    ds = LocomotionDataset(args.data)
    eid, vx, goal = ds.array("expert_id"), ds.array("base_lin_vel")[:, 0], ds.array("goal")[:, 0]
    handed, fresh = [], []
    for sl in ds.episode_slices():
        s, e = sl.start, sl.stop
        led = np.flatnonzero(eid[s:e] == HISTORY_ONLY_ID)
        if len(led):
            k = s + int(led[-1]) + 1  # the expert's first tick
            if k + max(AFTER) < e and goal[k] > 0.25:
                handed.append((len(led), vx[k - 1], *(vx[k + d] for d in AFTER)))
        elif s + max(FROM_STAND) < e and goal[s] > 0.25:
            fresh.append([vx[s + d] for d in FROM_STAND])
    handed = np.array(handed)
    print(
        "| policy ticks | episodes | last policy tick | "
        + " | ".join(f"+{d}" for d in AFTER)
        + " |"
    )
    print("|---|---|---|" + "---|" * len(AFTER))
    for lo, hi in ((5, 30), (30, 60), (60, 91)):
        rows = handed[(handed[:, 0] >= lo) & (handed[:, 0] < hi)] if len(handed) else handed
        if len(rows):
            cells = " | ".join(f"{v:.2f}" for v in rows[:, 1:].mean(axis=0))
            print(f"| {lo}-{hi - 1} | {len(rows)} | {cells} |")
    if fresh:
        cells = ", ".join(
            f"+{d}: {v:.2f}" for d, v in zip(FROM_STAND, np.mean(fresh, axis=0), strict=True)
        )
        print(f"experts from the stand ({len(fresh)} episodes), m/s: {cells}")


if __name__ == "__main__":
    main()
