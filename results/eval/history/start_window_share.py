"""The share of a training epoch's samples that are start windows, and the pace share among them.

    .venv/bin/python results/eval/history/start_window_share.py DATA START_REPEATS PACE_REPEATS

Used by walk_handover_rule.md to give the handover dataset the start dose per sample that the
1.5 x recipe has on go1_walk_v6n (the handed-over episodes have no start windows from the stand).
The walking-start share counts only start windows whose target tick has a moving goal: on data
whose episodes may begin standing (walk_stands_rule.md) the first windows of such an episode are
start windows of a stand, not of a walk.
"""

import argparse

from protocol.spaces import DEFAULT_HORIZON, is_stop_goal
from trainer.config import TrainConfig
from trainer.dataset import WindowSampler, load_zarr, split_episodes, ticks_since_restart


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("start_repeats", type=int)
    parser.add_argument("pace_repeats", type=int)
    parser.add_argument("--start-ticks", type=int, default=3)
    parser.add_argument("--history", type=int, default=16)
    args = parser.parse_args()
    data = load_zarr(args.data)
    train_eps, _ = split_episodes(data.num_episodes, TrainConfig().val_fraction, seed=0)
    sampler = WindowSampler(
        data,
        train_eps,
        args.history,
        DEFAULT_HORIZON,
        args.start_ticks,
        args.start_repeats,
        {"pace": args.pace_repeats},
    )
    rows = sampler._start + sampler._t
    early = ticks_since_restart(data.goals, data.episode_starts)[rows] <= args.start_ticks
    pace = data.expert_ids[rows] == list(data.meta.expert_names).index("pace")
    walking = early & ~is_stop_goal(data.goals[rows])
    print(
        f"{args.data}: {data.num_episodes} episodes, {len(sampler)} samples per epoch, "
        f"start share {early.mean():.4f}, pace share of start samples "
        f"{(early & pace).sum() / early.sum():.4f}, walking-start share {walking.mean():.4f}"
    )


if __name__ == "__main__":
    main()
