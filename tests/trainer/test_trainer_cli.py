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


def test_history_flag_sets_the_checkpoints_h(synthetic_zarr, tmp_path) -> None:
    run = tmp_path / "runs" / "h4"
    argv = ["train", "--data", str(synthetic_zarr), "--config", "tiny", "--out", str(run)]
    assert main([*argv, "--samples", "64", "--batch-size", "32", "--history", "4"]) == 0
    out = tmp_path / "h4.onnx"
    assert main(["export", str(run), "--out", str(out)]) == 0
    assert read_metadata(out)["history"] == 4


def test_history_flag_out_of_range_is_refused(synthetic_zarr, tmp_path, capsys) -> None:
    argv = ["train", "--data", str(synthetic_zarr), "--config", "tiny", "--out", str(tmp_path)]
    assert main([*argv, "--history", "0"]) != 0
    assert "history" in capsys.readouterr().err


def test_bad_values_are_one_line_errors(synthetic_zarr, tmp_path, capsys) -> None:
    argv = ["train", "--data", str(synthetic_zarr), "--config", "tiny", "--out", str(tmp_path)]
    for bad, needle in (
        (["--samples", "0"], "samples"),
        (["--batch-size", "0"], "batch_size"),
        (["--start-expert-repeats", "pace=3"], "start_ticks"),
        (["--action-quantile", "0.005"], "clip_sample"),  # valid alone, not with the default clip
    ):
        assert main([*argv, *bad]) == 2
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err
    missing = ["train", "--data", str(tmp_path / "none.zarr"), "--out", str(tmp_path / "r")]
    assert main(missing) == 2 and "no dataset" in capsys.readouterr().err
    run = ["--samples", "64", "--batch-size", "32", "--no-progress"]
    assert main([*argv, *run]) == 0
    assert main([*argv, *run, "--seed", "9"]) == 2  # resuming it with another seed
    assert "changed: seed" in capsys.readouterr().err


def test_start_expert_repeats_flag_reaches_the_run_config(synthetic_zarr, tmp_path, capsys) -> None:
    import json

    run = tmp_path / "weighted"
    argv = ["train", "--data", str(synthetic_zarr), "--config", "tiny", "--out", str(run)]
    starts = ["--start-ticks", "2", "--start-repeats", "1"]
    assert (
        main(
            [
                *argv,
                "--samples",
                "64",
                "--batch-size",
                "32",
                *starts,
                "--start-expert-repeats",
                "toy-trot=3",
            ]
        )
        == 0
    )
    config = json.loads((run / "config.json").read_text())
    assert config["train"]["start_expert_repeats"] == {"toy-trot": 3}
    assert main([*argv, *starts, "--start-expert-repeats", "toy-trot:3"]) != 0
    assert "EXPERT=COUNT" in capsys.readouterr().err
