"""The training loop on a tiny synthetic dataset: loss goes down, resume is exact, run dir."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from trainer.config import get_config
from trainer.rundir import load_run
from trainer.train import train


def _tiny(steps: int, *, name: str = "tiny", val_every: int = 10, ckpt_every: int = 10):
    cfg = get_config(name)
    b = 32
    cfg.train = dataclasses.replace(
        cfg.train,
        samples=steps * b,
        batch_size=b,
        lr=2e-3,
        warmup_samples=2 * b,
        val_fraction=0.25,
        val_max_samples=64,
        val_every_samples=val_every * b,
        checkpoint_every_samples=ckpt_every * b,
        num_threads=1,
    )
    return cfg


@pytest.mark.parametrize("name", ["tiny", "tiny/tf-rhc"])
def test_loss_decreases(synthetic_zarr, tmp_path, name: str) -> None:
    summary = train(synthetic_zarr, _tiny(60, name=name), tmp_path, progress=False)
    rows = json.loads((tmp_path / "metrics.json").read_text())
    assert summary["step"] == 60 and len(rows) == 6
    assert rows[-1]["train_loss"] < 0.7 * rows[0]["train_loss"]
    assert rows[-1]["val_loss"] < rows[0]["val_loss"]
    for f in (
        "config.json",
        "dataset.json",
        "normalizer.json",
        "last.pt",
        "metrics.csv",
        "loss_curve.png",
    ):
        assert (tmp_path / f).is_file(), f
    info = json.loads((tmp_path / "dataset.json").read_text())
    assert info["fingerprint"] == "synthetic-test" and len(info["stand_action"]) == 12


def test_resume_matches_an_uninterrupted_run(synthetic_zarr, tmp_path) -> None:
    cfg = _tiny(20, val_every=5, ckpt_every=100)
    train(synthetic_zarr, cfg, tmp_path / "full", progress=False)
    train(synthetic_zarr, cfg, tmp_path / "split", progress=False, stop_after_steps=8)
    assert load_run(tmp_path / "split").step == 8
    train(synthetic_zarr, cfg, tmp_path / "split", progress=False)
    full = torch.load(tmp_path / "full" / "last.pt", weights_only=False)
    split = torch.load(tmp_path / "split" / "last.pt", weights_only=False)
    assert full["step"] == split["step"] == 20
    for key in ("model", "ema"):
        for name, value in full[key].items():
            torch.testing.assert_close(split[key][name], value, atol=0, rtol=0, msg=f"{key}.{name}")
    assert [r["train_loss"] for r in full["metrics"]] == [r["train_loss"] for r in split["metrics"]]


def test_resume_refuses_a_different_model(synthetic_zarr, tmp_path) -> None:
    train(synthetic_zarr, _tiny(2), tmp_path, progress=False)
    other = _tiny(2)
    other.model = dataclasses.replace(other.model, d_model=64)
    with pytest.raises(ValueError, match="`config` model must match"):
        train(synthetic_zarr, other, tmp_path, progress=False)


def test_resume_refuses_another_seed_or_batch_size(synthetic_zarr, tmp_path) -> None:
    train(synthetic_zarr, _tiny(2), tmp_path, progress=False)
    for change in ({"seed": 5}, {"batch_size": 4}, {"lr": 1e-4}, {"adam_betas": (0.9, 0.99)}):
        other = _tiny(4)
        other.train = dataclasses.replace(other.train, **change)
        with pytest.raises(ValueError, match="changed: (seed|global batch|lr|adam_betas)"):
            train(synthetic_zarr, other, tmp_path, progress=False)
    assert load_run(tmp_path).step == 2  # nothing written by the refusals
    train(synthetic_zarr, _tiny(4), tmp_path, progress=False)  # a longer budget resumes
    assert load_run(tmp_path).step == 4


def test_quantile_actions_need_a_sampler_clip_beyond_them(synthetic_zarr, tmp_path) -> None:
    cfg = _tiny(2)
    cfg.train = dataclasses.replace(cfg.train, action_quantile=0.005)
    with pytest.raises(ValueError, match="clip_sample"):
        train(synthetic_zarr, cfg, tmp_path / "clip1", progress=False)
    cfg.model = dataclasses.replace(cfg.model, clip_sample=5.0)
    assert train(synthetic_zarr, cfg, tmp_path / "clip5", progress=False)["step"] == 2


def test_resume_refuses_other_data(synthetic_zarr, tmp_path) -> None:
    import zarr

    from tests.support.datasets import synthetic_episodes, write_replay_zarr

    train(synthetic_zarr, _tiny(2), tmp_path / "run", progress=False)
    other = write_replay_zarr(tmp_path / "other.zarr", synthetic_episodes(seed=1))
    zarr.open_group(str(other), mode="r+").attrs["fingerprint"] = "another-dataset"
    with pytest.raises(ValueError, match="fingerprint is synthetic-test.*another-dataset"):
        train(other, _tiny(4), tmp_path / "run", progress=False)
    assert load_run(tmp_path / "run").step == 2  # the refused resume wrote nothing


def test_load_run_gives_a_sampling_policy(synthetic_zarr, tmp_path) -> None:
    train(synthetic_zarr, _tiny(3), tmp_path, progress=False)
    run = load_run(tmp_path)
    b = 2
    with torch.no_grad():
        actions = run.policy.sample(
            torch.zeros(b, 8, 30),
            torch.zeros(b, 8, 12),
            torch.zeros(b, 8, 3),
            torch.randn(b, 10, 4, 12),
        )
    assert actions.shape == (b, 4, 12) and torch.isfinite(actions).all()
    assert run.dataset_info["pd_gains"]["kp"] == 40.0
