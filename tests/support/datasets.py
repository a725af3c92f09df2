"""A tiny synthetic dataset in sim/'s zarr replay-buffer layout, for the trainer tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

HOME = np.array([0.0, 0.9, -1.8] * 4, dtype=np.float32)
STAND = HOME.copy()
LEG_PHASE = np.repeat(np.array([0.0, np.pi, np.pi, 0.0]), 3)  # trot: diagonal pairs in phase


def synthetic_episodes(
    num_episodes: int = 8, length: int = 64, seed: int = 0
) -> dict[str, np.ndarray]:
    """A learnable toy gait: actions follow a phase clock scaled by the commanded speed and the
    measured joint positions lag the targets by one tick, so the history reveals the phase."""
    rng = np.random.default_rng(seed)
    states, actions, goals, ends = [], [], [], []
    for _ in range(num_episodes):
        vx, yaw, height = rng.uniform(0.0, 0.8), rng.uniform(-0.5, 0.5), rng.uniform(0.22, 0.30)
        phase0 = rng.uniform(0, 2 * np.pi)
        t = np.arange(length)[:, None]
        phase = phase0 + 2 * np.pi * 2.5 * 0.02 * t + LEG_PHASE[None, :]
        amp = 0.1 + 0.3 * vx
        a = HOME[None, :] + amp * np.sin(phase) * np.tile([0.2, 1.0, -1.0], 4)[None, :]
        q = np.concatenate([STAND[None], a[:-1]], axis=0) + rng.normal(0, 0.01, a.shape)
        qd = np.diff(np.concatenate([q[:1], q], axis=0), axis=0) / 0.02
        grav = np.tile([0.0, 0.0, -1.0], (length, 1)) + rng.normal(0, 0.01, (length, 3))
        ang = np.tile([0.0, 0.0, yaw], (length, 1)) + rng.normal(0, 0.02, (length, 3))
        states.append(np.concatenate([q, qd, grav, ang], axis=1))
        actions.append(a)
        goals.append(np.tile([vx, yaw, height], (length, 1)))
        ends.append(length * (len(ends) + 1))
    return {
        "state": np.concatenate(states).astype(np.float32),
        "action": np.concatenate(actions).astype(np.float32),
        "goal": np.concatenate(goals).astype(np.float32),
        "episode_ends": np.asarray(ends, dtype=np.int64),
    }


def write_replay_zarr(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    import zarr

    root = zarr.open_group(str(path), mode="w")
    data = root.create_group("data")
    for key in ("state", "action", "goal"):
        data.create_array(key, data=arrays[key])
    data.create_array("expert_id", data=np.zeros(arrays["state"].shape[0], dtype=np.int32))
    meta = root.create_group("meta")
    meta.create_array("episode_ends", data=arrays["episode_ends"])
    root.attrs.update(
        {
            "stand_action": STAND.tolist(),
            "goal_ranges": {"vx": [0.0, 0.8], "yaw_rate": [-0.5, 0.5], "height": [0.22, 0.30]},
            "default_goal": {"vx": 0.0, "yaw_rate": 0.0, "height": 0.26},
            "pd_gains": {"kp": 40.0, "kd": 1.0},
            "fingerprint": "synthetic-test",
            "expert_names": ["toy-trot"],
        }
    )
    return path
