"""`diffuseloco train` / `export` end to end through the real CLI entry point."""

from __future__ import annotations

import argparse

from diffuseloco_cli.main import main
from trainer.cli import register
from trainer.export import read_metadata


def test_register_adds_train_and_export() -> None:
    sub = argparse.ArgumentParser().add_subparsers()
    register(sub)
    assert {"train", "export"} <= set(sub.choices)


def test_train_then_export(synthetic_zarr, tmp_path) -> None:
    run = tmp_path / "runs" / "tiny"
    rc = main(
        [
            "train",
            "--data",
            str(synthetic_zarr),
            "--config",
            "tiny",
            "--out",
            str(run),
            "--samples",
            "128",
            "--batch-size",
            "32",
            "--no-progress",
        ]
    )
    assert rc == 0 and (run / "last.pt").is_file()
    out = tmp_path / "tiny.onnx"
    assert main(["export", str(run), "--out", str(out)]) == 0
    assert read_metadata(out)["sampler"] == "ddpm"
