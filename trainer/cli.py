"""`diffuseloco train` and `diffuseloco export`; torch is imported only inside the commands.

diffuseloco train --data data/smoke.zarr --config small --out runs/small --samples 200000
diffuseloco export runs/small --out checkpoints/small.onnx [--sampler ddim --steps 5] [--graph traced]
    [--weights int8|int8dyn]
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from protocol.codec import MAX_HISTORY
from protocol.settings import POSITIONAL, Settings, SettingsError, add_arguments, from_args
from trainer.config import ExperimentConfig, config_names, get_config

logger = logging.getLogger(__name__)


class TrainSettings(Settings):
    """What `diffuseloco train` can be told (flags, DIFFUSELOCO_* variables, a config file)."""

    data: str = Field(description="zarr dataset path")
    config: str = Field("walk", description=f"preset: {', '.join(config_names())}")
    out: str = Field(description="run directory (resumed when it holds last.pt)")
    samples: int | None = Field(None, description="budget in samples")
    epochs: float | None = Field(None, description="budget in epochs")
    batch_size: int | None = Field(None, description="samples per step")
    lr: float | None = Field(None, description="learning rate")
    seed: int | None = Field(None, description="seed of the run")
    num_threads: int | None = Field(None, description="CPU threads (0: all)")
    experts: str | None = Field(
        None, description="train on these experts' episodes only, e.g. trot,pace"
    )
    start_ticks: int | None = Field(
        None, description="oversample windows whose target tick is <= this (leaving a stand)"
    )
    start_repeats: int | None = Field(None, description="extra copies per epoch of those windows")
    start_expert_repeats: str | None = Field(
        None,
        description="per-expert extra copies of those windows instead, e.g. pace=150 "
        "(by the expert acting at the target tick; the policy never sees it)",
    )
    prediction: Literal["epsilon", "sample"] | None = Field(
        None, description="what the denoiser predicts (default: the config's, epsilon)"
    )
    clip_sample: float | None = Field(None, description="|x0| bound, normalized")
    dropout: float | None = Field(None, description="dropout in the decoder (attention and MLP)")
    history: int | None = Field(
        None,
        ge=1,
        le=MAX_HISTORY,
        description="h, the I/O and goal tokens the policy sees (paper: 8)",
    )
    train_steps: int | None = Field(None, description="K of the DDPM schedule")
    action_quantile: float | None = Field(
        None, description="fit the action normalizer on the [q, 1-q] quantiles instead of min/max"
    )
    device: str | None = Field(None, description="cpu or cuda (default: cuda when available)")
    resume: bool = Field(False, description="resume from OUT/last.pt (automatic when it exists)")
    no_progress: bool = Field(False, description="no tqdm bar")

    @field_validator("config")
    @classmethod
    def _known_config(cls, value: str) -> str:
        if value not in config_names():
            raise ValueError(f"`config` must be one of {config_names()}. Got {value!r}.")
        return value

    @field_validator("start_expert_repeats")
    @classmethod
    def _expert_counts(cls, value: str | None) -> str | None:
        if value is not None:
            parse_expert_counts(value)
        return value

    @model_validator(mode="after")
    def _one_budget(self) -> TrainSettings:
        if self.samples is not None and self.epochs is not None:
            raise ValueError("argument --epochs: not allowed with argument --samples")
        return self


def parse_expert_counts(text: str) -> dict[str, int]:
    """'pace=150,trot=60' -> {'pace': 150, 'trot': 60}; a clear error for anything else."""
    counts: dict[str, int] = {}
    for item in (part.strip() for part in text.split(",")):
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip().isdigit():
            raise ValueError(
                f"expected EXPERT=COUNT[,EXPERT=COUNT...], e.g. pace=150. Got {text!r}."
            )
        counts[name.strip()] = int(value)
    return counts


def experiment_config(settings: TrainSettings) -> ExperimentConfig:
    """The trainer.config.ExperimentConfig `settings` describe: the preset with every given
    value replaced. SettingsError naming the value a config refuses."""
    cfg = get_config(settings.config)
    overrides: dict = {}
    if settings.samples is not None:
        overrides["samples"] = settings.samples
    if settings.epochs is not None:
        overrides["epochs"] = settings.epochs
    if settings.experts:
        overrides["experts"] = tuple(e.strip() for e in settings.experts.split(",") if e.strip())
    for name in ("batch_size", "seed", "lr", "num_threads", "start_ticks", "start_repeats"):
        value = getattr(settings, name)
        if value is not None:
            overrides[name] = value
    if settings.action_quantile is not None:
        overrides["action_quantile"] = settings.action_quantile
    if settings.start_expert_repeats:
        overrides["start_expert_repeats"] = parse_expert_counts(settings.start_expert_repeats)
    try:  # the configs check their values: a bad one is a bad setting, one line and exit 2
        cfg.train = dataclasses.replace(cfg.train, **overrides)
    except ValueError as exc:
        raise SettingsError(str(exc)) from exc
    model: dict = {}
    if settings.prediction is not None:
        model["prediction"] = settings.prediction
    if settings.clip_sample is not None:
        model["clip_sample"] = settings.clip_sample
    if settings.dropout is not None:
        model["attn_dropout"] = settings.dropout
    if settings.history is not None:
        model["history"] = settings.history
    if settings.train_steps is not None:
        model["train_steps"] = settings.train_steps
        if cfg.model.sampler == "ddpm":  # DDPM samples every training step
            model["sampling_steps"] = settings.train_steps
    try:
        cfg.model = dataclasses.replace(cfg.model, **model)
    except ValueError as exc:
        raise SettingsError(str(exc)) from exc
    return cfg


def _train(args: argparse.Namespace) -> int:
    from trainer.train import ConfigConflict, ResumeMismatch, train

    settings: TrainSettings = from_args(args)
    cfg = experiment_config(settings)
    if not Path(settings.data).exists():
        raise SettingsError(f"`data`: no dataset at {settings.data}")
    out = Path(settings.out)
    if (out / "last.pt").is_file() and not settings.resume:
        logger.info(
            "%s/last.pt exists: resuming (pass --resume to say so, --out elsewhere to restart)", out
        )
    try:
        summary = train(
            settings.data,
            cfg,
            out,
            resume=True,
            device=settings.device,
            progress=not settings.no_progress,
        )
    except KeyboardInterrupt:
        print(f"interrupted; resume with the same command (checkpoint in {out / 'last.pt'})")
        return 130
    except (ResumeMismatch, ConfigConflict) as exc:
        raise SettingsError(str(exc)) from exc
    finally:
        _close_distributed()
    if int(os.environ.get("RANK", "0")) != 0:
        return 0
    print(
        f"trained {summary['step']}/{summary['total_steps']} steps "
        f"({summary['samples_seen']} samples) into {summary['run_dir']}: {summary['metrics']}"
    )
    return 0


def _close_distributed() -> None:
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


class ExportSettings(Settings):
    """What `diffuseloco export` can be told."""

    run_dir: str = Field(
        description="training run directory (holds last.pt), or an fp32 .onnx checkpoint to "
        "quantize without its run (with --weights int8 or int8dyn)",
        json_schema_extra=POSITIONAL,
    )
    out: str | None = Field(None, description="output .onnx (default checkpoints/RUN.onnx)")
    sampler: Literal["ddpm", "ddim"] | None = Field(None, description="sampler of the graph")
    steps: int | None = Field(None, description="sampling steps (DDIM)")
    graph: Literal["fused", "traced"] = Field(
        "fused",
        description="fused: few fused ORT nodes per step; traced: torch.onnx.export of the loop",
    )
    weights: Literal["fp32", "int8", "int8dyn"] = Field(
        "fp32",
        description="int8: 8-bit per-step weight matrices; int8dyn: 8-bit activations and "
        "weights (ORT dynamic quantization, AMX/VNNI QGEMM); both fused graph only, lossy, "
        "check closed-loop",
    )


def _export(args: argparse.Namespace) -> int:
    from trainer.export import export_run

    settings: ExportSettings = from_args(args)
    run_dir = Path(settings.run_dir)
    if run_dir.suffix == ".onnx":
        return _quantize(settings)
    out = Path(settings.out) if settings.out else Path("checkpoints") / f"{run_dir.name}.onnx"
    path = export_run(
        settings.run_dir,
        out,
        sampler=settings.sampler,
        steps=settings.steps,
        graph=settings.graph,
        weights=settings.weights,
    )
    print(f"wrote {path}")
    return 0


def _quantize(settings: ExportSettings) -> int:
    """`export CHECKPOINT.onnx --weights int8|int8dyn`: the 8-bit form of a shipped file."""
    from google.protobuf.message import DecodeError

    from trainer.export import quantize_checkpoint

    src = Path(settings.run_dir)
    if settings.weights == "fp32" or settings.sampler is not None or settings.steps is not None:
        print(
            "diffuseloco export: an .onnx source can only be quantized (--weights int8 or "
            "int8dyn); its sampler and steps are fixed, export its run to change them",
            file=sys.stderr,
        )
        return 2
    out = (
        Path(settings.out) if settings.out else src.with_name(f"{src.stem}_{settings.weights}.onnx")
    )
    try:
        path = quantize_checkpoint(src, out, weights=settings.weights)
    except (FileNotFoundError, KeyError, ValueError, DecodeError) as exc:  # bad file or metadata
        print(f"diffuseloco export: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a DiffuseLoco policy on a zarr dataset")
    add_arguments(p, TrainSettings)
    p.set_defaults(func=_train)

    e = sub.add_parser("export", help="export a training run to an ONNX checkpoint")
    add_arguments(e, ExportSettings)
    e.set_defaults(func=_export)
