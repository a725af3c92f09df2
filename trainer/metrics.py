"""Training metrics: one row per logging step, written as CSV, JSON and a loss curve PNG."""

from __future__ import annotations

import csv
import io
import logging
import math
from pathlib import Path
from typing import Any

from trainer.rundir import atomic_write_bytes, write_json

logger = logging.getLogger(__name__)

FIELDS: tuple[str, ...] = (
    "step",
    "samples",
    "epoch",
    "lr",
    "train_loss",
    "val_loss",
    "val_action_mse",
    "samples_per_s",
    "elapsed_s",
)


def write_metrics(run_dir: Path, rows: list[dict[str, Any]], title: str = "") -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=FIELDS, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(run_dir / "metrics.csv", buf.getvalue().encode())
    write_json(run_dir / "metrics.json", [{k: _json_value(v) for k, v in r.items()} for r in rows])
    plot_loss_curve(run_dir / "loss_curve.png", rows, title)


def plot_loss_curve(path: Path, rows: list[dict[str, Any]], title: str = "") -> None:
    """Train and validation loss against samples seen, log scale (like the paper's Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def series(key: str) -> tuple[list[float], list[float]]:
        pts = [(r["samples"], r[key]) for r in rows if _finite(r.get(key))]
        return [p[0] for p in pts], [p[1] for p in pts]

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    for key, label in (("train_loss", "train"), ("val_loss", "validation (EMA)")):
        x, y = series(key)
        if x:
            ax.plot(x, y, label=label)
    ax.set_xlabel("samples seen")
    ax.set_ylabel("loss")
    if any(series("train_loss")[1]):
        ax.set_yscale("log")
    ax.set_title(title or "training loss")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value) and value > 0


def _json_value(value: Any) -> Any:
    # Strict JSON has no NaN: a missing validation value becomes null.
    return None if isinstance(value, float) and not math.isfinite(value) else value
