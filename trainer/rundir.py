"""The run directory: what a training run leaves behind and how to load it back.

runs/NAME/
  config.json        ExperimentConfig (model + train) and the data path
  dataset.json       fingerprint, goal ranges, default goal, PD gains, stand_action, experts
  normalizer.json    min-max statistics (also inside every .pt as buffers)
  last.pt            model, EMA, optimizer, LR schedule, step, RNG states, metrics (atomic)
  metrics.csv/.json  train/val loss per logging step; loss_curve.png
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from trainer.config import ExperimentConfig
from trainer.policy import DiffusionPolicy

CONFIG_FILE = "config.json"
DATASET_FILE = "dataset.json"
NORMALIZER_FILE = "normalizer.json"
CHECKPOINT_FILE = "last.pt"


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; run files are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """torch.save to a temp file in the same folder, then rename: never a half-written last.pt."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())  # on disk before the rename, or a power cut can truncate last.pt
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass
class LoadedRun:
    """A trained policy (EMA weights unless asked otherwise) and its run metadata."""

    policy: DiffusionPolicy
    config: ExperimentConfig
    dataset_info: dict[str, Any]
    step: int
    samples_seen: int
    run_dir: Path


def load_run(run_dir: str | Path, *, ema: bool = True, map_location: str = "cpu") -> LoadedRun:
    """Load `run_dir/last.pt` into a `DiffusionPolicy` in eval mode."""
    run_dir = Path(run_dir)
    ckpt_path = run_dir / CHECKPOINT_FILE
    if not ckpt_path.is_file():
        raise FileNotFoundError(f"no checkpoint at {ckpt_path}")
    ckpt = torch.load(ckpt_path, map_location=map_location, weights_only=False)
    config = ExperimentConfig.from_dict(ckpt["config"])
    policy = DiffusionPolicy(config.model)
    policy.load_state_dict(ckpt["ema" if ema else "model"])
    policy.eval()
    return LoadedRun(
        policy=policy,
        config=config,
        dataset_info=dict(ckpt.get("dataset_info", {})),
        step=int(ckpt["step"]),
        samples_seen=int(ckpt.get("samples_seen", 0)),
        run_dir=run_dir,
    )
