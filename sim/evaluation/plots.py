"""Trial plots: a foot-contact map (paper Fig. 4) and commanded-vs-measured velocity."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from protocol.spaces import LEGS
from sim.evaluation.rollout import Trial


def plot_trial(trial: Trial, out_dir: str | Path, name: str, window: float = 3.0) -> list[Path]:
    """Write `<name>_contacts.png` and `<name>_velocity.png`; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    # Contact map over a window of the steady part.
    t0 = min(3.0, max(0.0, trial.duration - window))
    sel = (trial.time >= t0) & (trial.time < t0 + window)
    fig, ax = plt.subplots(figsize=(8, 2.2))
    dt = float(np.median(np.diff(trial.time))) if len(trial.time) > 1 else 0.02
    for k in range(len(LEGS)):
        on = trial.time[sel][trial.contacts[sel, k]]
        ax.broken_barh([(t - dt, dt) for t in on], (k - 0.4, 0.8), color="black")
    ax.set_yticks(range(4), LEGS)
    ax.invert_yaxis()
    ax.set_xlabel("time (s)")
    ax.set_title(f"{name}: foot contacts")
    fig.tight_layout()
    paths.append(out / f"{name}_contacts.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    # Velocity tracking.
    fig, axes = plt.subplots(2, 1, figsize=(8, 4), sharex=True)
    for ax, measured, col, label in (
        (axes[0], trial.vx, 0, "forward velocity (m/s)"),
        (axes[1], trial.yaw_rate, 1, "yaw rate (rad/s)"),
    ):
        ax.plot(trial.time, measured, lw=0.8, label="measured")
        ax.plot(trial.time, trial.goal[:, col], "k--", lw=1.0, label="commanded")
        ax.set_ylabel(label)
    axes[0].legend(loc="lower right")
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    paths.append(out / f"{name}_velocity.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths
