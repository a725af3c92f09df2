"""`diffuseloco train` and `diffuseloco export`; torch is imported only inside the commands.

diffuseloco train --data data/smoke.zarr --config small --out runs/small --samples 200000
diffuseloco export runs/small --out checkpoints/small.onnx [--sampler ddim --steps 5] [--graph traced]
    [--weights int8]
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
from pathlib import Path

logger = logging.getLogger(__name__)


def _train(args: argparse.Namespace) -> int:
    from trainer.config import get_config
    from trainer.train import train

    cfg = get_config(args.config)
    overrides: dict = {}
    if args.samples is not None:
        overrides["samples"] = args.samples
    if args.epochs is not None:
        overrides["epochs"] = args.epochs
    if args.experts:
        overrides["experts"] = tuple(e.strip() for e in args.experts.split(",") if e.strip())
    for name in ("batch_size", "seed", "lr", "num_threads", "start_ticks", "start_repeats"):
        value = getattr(args, name)
        if value is not None:
            overrides[name] = value
    if args.action_quantile is not None:
        overrides["action_quantile"] = args.action_quantile
    cfg.train = dataclasses.replace(cfg.train, **overrides)
    model: dict = {}
    if args.prediction is not None:
        model["prediction"] = args.prediction
    if args.clip_sample is not None:
        model["clip_sample"] = args.clip_sample
    if args.dropout is not None:
        model["attn_dropout"] = args.dropout
    if args.train_steps is not None:
        model["train_steps"] = args.train_steps
        if cfg.model.sampler == "ddpm":  # DDPM samples every training step
            model["sampling_steps"] = args.train_steps
    cfg.model = dataclasses.replace(cfg.model, **model)
    out = Path(args.out)
    if (out / "last.pt").is_file() and not args.resume:
        logger.info(
            "%s/last.pt exists: resuming (pass --resume to say so, --out elsewhere to restart)", out
        )
    try:
        summary = train(
            args.data, cfg, out, resume=True, device=args.device, progress=not args.no_progress
        )
    except KeyboardInterrupt:
        print(f"interrupted; resume with the same command (checkpoint in {out / 'last.pt'})")
        return 130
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


def _export(args: argparse.Namespace) -> int:
    from trainer.export import export_run

    out = Path(args.out) if args.out else Path("checkpoints") / f"{Path(args.run_dir).name}.onnx"
    path = export_run(
        args.run_dir,
        out,
        sampler=args.sampler,
        steps=args.steps,
        graph=args.graph,
        weights=args.weights,
    )
    print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from trainer.config import config_names

    p = sub.add_parser("train", help="train a DiffuseLoco policy on a zarr dataset")
    p.add_argument(
        "--data",
        required="DIFFUSELOCO_DATA" not in os.environ,
        default=os.environ.get("DIFFUSELOCO_DATA"),
        help="zarr dataset path (env DIFFUSELOCO_DATA)",
    )
    p.add_argument(
        "--config", default=os.environ.get("DIFFUSELOCO_CONFIG", "walk"), choices=config_names()
    )
    p.add_argument("--out", required=True, help="run directory (resumed when it holds last.pt)")
    budget = p.add_mutually_exclusive_group()
    budget.add_argument(
        "--samples",
        type=int,
        default=os.environ.get("DIFFUSELOCO_SAMPLES") or None,
        help="budget in samples",
    )
    budget.add_argument("--epochs", type=float, default=None, help="budget in epochs")
    p.add_argument("--batch-size", dest="batch_size", type=int, default=None)
    p.add_argument("--lr", type=float, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument(
        "--num-threads", dest="num_threads", type=int, default=None, help="CPU threads (0: all)"
    )
    p.add_argument(
        "--experts", default=None, help="train on these experts' episodes only, e.g. trot,pace"
    )
    p.add_argument(
        "--start-ticks",
        dest="start_ticks",
        type=int,
        default=None,
        help="oversample windows whose target tick is <= this (leaving a stand)",
    )
    p.add_argument(
        "--start-repeats",
        dest="start_repeats",
        type=int,
        default=None,
        help="extra copies per epoch of those windows",
    )
    p.add_argument(
        "--prediction",
        choices=("epsilon", "sample"),
        default=None,
        help="what the denoiser predicts (default: the config's, epsilon)",
    )
    p.add_argument(
        "--clip-sample", dest="clip_sample", type=float, default=None, help="|x0| bound, normalized"
    )
    p.add_argument(
        "--dropout", type=float, default=None, help="dropout in the decoder (attention and MLP)"
    )
    p.add_argument(
        "--train-steps", dest="train_steps", type=int, default=None, help="K of the DDPM schedule"
    )
    p.add_argument(
        "--action-quantile",
        dest="action_quantile",
        type=float,
        default=None,
        help="fit the action normalizer on the [q, 1-q] quantiles instead of min/max",
    )
    p.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    p.add_argument(
        "--resume", action="store_true", help="resume from OUT/last.pt (automatic when it exists)"
    )
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    p.set_defaults(func=_train)

    e = sub.add_parser("export", help="export a training run to an ONNX checkpoint")
    e.add_argument("run_dir", help="training run directory (holds last.pt)")
    e.add_argument("--out", default=None, help="output .onnx (default checkpoints/RUN.onnx)")
    e.add_argument("--sampler", choices=("ddpm", "ddim"), default=None)
    e.add_argument("--steps", type=int, default=None, help="sampling steps (DDIM)")
    e.add_argument(
        "--graph",
        choices=("fused", "traced"),
        default="fused",
        help="fused: few fused ORT nodes per step (default); traced: torch.onnx.export of the loop",
    )
    e.add_argument(
        "--weights",
        choices=("fp32", "int8"),
        default="fp32",
        help="int8: 8-bit per-step weight matrices (fused graph; lossy, check it closed-loop)",
    )
    e.set_defaults(func=_export)
