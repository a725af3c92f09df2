"""The training loop: AdamW, warm-up + cosine LR, EMA, validation, atomic checkpoints, resume.

Run:
    diffuseloco train --data data/smoke.zarr --config small --out runs/small --samples 200000
    torchrun --nproc_per_node 4 -m diffuseloco_cli.main train --data ... --config walk --out ...

The budget is in samples (FACTS.md: throughput is flat in batch size), or in epochs. With
WORLD_SIZE > 1 (torchrun) each rank trains on its own shard of every epoch's permutation through
DistributedDataParallel; rank 0 logs and writes checkpoints. An existing `last.pt` in the run dir
is resumed automatically; the run is a deterministic function of the seed, interrupted or not.
"""

from __future__ import annotations

import copy
import logging
import math
import os
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from trainer.config import ExperimentConfig
from trainer.dataset import LocomotionDataset, WindowSampler, load_zarr, split_episodes
from trainer.metrics import write_metrics
from trainer.model import optim_groups
from trainer.policy import DiffusionPolicy
from trainer.rundir import (
    CHECKPOINT_FILE,
    CONFIG_FILE,
    DATASET_FILE,
    NORMALIZER_FILE,
    save_checkpoint,
    write_json,
)

logger = logging.getLogger(__name__)


class ResumeMismatch(ValueError):
    """The run folder holds a run that these settings or this data cannot continue."""


class ConfigConflict(ValueError):
    """Two settings that are each valid but cannot train together."""


# TrainConfig fields a resumed run must keep (the budget may grow: the lineage runs 3 M -> 6 M -> 12 M),
# besides the global batch (batch_size x ranks: a 2-rank run may go on in 1 rank at twice the batch).
# A resume restores the optimizer's state, its learning rate, weight decay and betas included:
# other values given for those would be recorded in config.json and the export, and not used.
RESUME_FIXED_TRAIN_FIELDS = ("seed", "val_fraction", "lr", "weight_decay", "adam_betas")


@dataclass
class DistContext:
    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def setup_distributed(device: str | None = None) -> DistContext:
    """torchrun sets WORLD_SIZE/RANK/LOCAL_RANK; a plain process is rank 0 of 1."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    cuda = torch.cuda.is_available() if device is None else device.startswith("cuda")
    dev = torch.device(f"cuda:{local_rank}" if cuda else "cpu")
    if cuda:
        torch.cuda.set_device(dev)
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group(backend="nccl" if cuda else "gloo")
    rank = torch.distributed.get_rank() if world > 1 else 0
    return DistContext(rank=rank, world=world, device=dev)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


class EMA:
    """Exponential moving average of the policy (diffusion_policy's EMAModel schedule)."""

    def __init__(self, policy: nn.Module, power: float, max_decay: float) -> None:
        self.model = copy.deepcopy(policy).eval().requires_grad_(False)
        self.power, self.max_decay = power, max_decay

    def decay(self, step: int) -> float:
        return min(self.max_decay, max(0.0, 1.0 - (1.0 + step) ** -self.power))

    @torch.no_grad()
    def update(self, policy: nn.Module, step: int) -> None:
        d = self.decay(step)
        for ema_p, p in zip(self.model.parameters(), policy.parameters(), strict=True):
            ema_p.lerp_(p.detach(), 1.0 - d)
        for ema_b, b in zip(self.model.buffers(), policy.buffers(), strict=True):
            ema_b.copy_(b)


def lr_lambda(warmup: int, total: int):
    def f(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        progress = (step - warmup) / max(1, total - warmup)
        return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))

    return f


@torch.no_grad()
def evaluate(
    policy: DiffusionPolicy, sampler: WindowSampler, cfg: ExperimentConfig, device
) -> dict:
    """EMA validation: the training loss and the sampled-action MSE (normalized units)."""
    if len(sampler) == 0:
        return {"val_loss": float("nan"), "val_action_mse": float("nan")}
    policy.eval()
    gen = torch.Generator(device=device).manual_seed(cfg.train.seed + 12345)
    ids = np.random.default_rng(cfg.train.seed).permutation(len(sampler))
    ids = ids[: cfg.train.val_max_samples]
    losses, mses, count = 0.0, 0.0, 0
    bs = min(1024, cfg.train.val_max_samples)
    for i in range(0, len(ids), bs):
        batch = sampler.batch(ids[i : i + bs], device)
        b = batch["action"].shape[0]
        losses += float(policy.compute_loss(batch, generator=gen)) * b
        s = policy.sampling_steps()
        noise = torch.randn((b, s, *batch["action"].shape[1:]), generator=gen, device=device)
        pred = policy.sample(batch["state"], batch["prev_action"], batch["goal"], noise)
        norm = policy.normalizer.action
        mses += float(((norm.normalize(pred) - norm.normalize(batch["action"])) ** 2).mean()) * b
        count += b
    return {"val_loss": losses / count, "val_action_mse": mses / count}


def _rng_state() -> dict[str, Any]:
    return {
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        "numpy": np.random.get_state(),
        "python": random.getstate(),
    }


def _set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    if state.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def train(
    data: str | Path | LocomotionDataset,
    cfg: ExperimentConfig,
    out_dir: str | Path,
    *,
    resume: bool = True,
    device: str | None = None,
    progress: bool = True,
    stop_after_steps: int | None = None,
) -> dict[str, Any]:
    """Train `cfg` on a zarr path (or a loaded dataset) into `out_dir`; returns a summary.

    `stop_after_steps` ends the run early after that many optimizer steps with a checkpoint, as
    an interruption would (used by the resume test).
    """
    tc, mc = cfg.train, cfg.model
    if tc.action_quantile > 0 and mc.clip_sample <= 1.0:
        # The quantile normalizer maps [q, 1 - q] onto +-1; a sampler clipped at +-1 could never
        # produce the 2q of the targets beyond it.
        raise ConfigConflict(
            f"`action_quantile` {tc.action_quantile} puts the action tails beyond +-1, where "
            f"`clip_sample` {mc.clip_sample} cuts every sample: pass a larger clip_sample (the "
            "ablations use 5)."
        )
    ctx = setup_distributed(device)
    out = Path(out_dir)
    if ctx.device.type == "cpu":
        torch.set_num_threads(tc.num_threads or os.cpu_count() or 1)
    seed_everything(tc.seed + ctx.rank)

    dataset = data if isinstance(data, LocomotionDataset) else load_zarr(data, tc.experts)
    train_eps, val_eps = split_episodes(dataset.num_episodes, tc.val_fraction, tc.seed)
    train_s = WindowSampler(
        dataset,
        train_eps,
        mc.history,
        mc.horizon,
        tc.start_ticks,
        tc.start_repeats,
        tc.start_expert_repeats,
    )
    val_s = WindowSampler(dataset, val_eps, mc.history, mc.horizon)
    per_step = tc.batch_size * ctx.world
    shard = len(train_s) // ctx.world
    if shard < tc.batch_size:
        raise ValueError(
            f"`batch_size` ({tc.batch_size}) exceeds the training windows per rank ({shard})."
        )
    steps_per_epoch = shard // tc.batch_size
    budget = int(tc.epochs * len(train_s)) if tc.epochs is not None else tc.samples
    total_steps = max(1, budget // per_step)
    warmup = min(tc.warmup_samples // per_step, total_steps // 5)
    val_every = max(1, tc.val_every_samples // per_step)
    ckpt_every = max(1, tc.checkpoint_every_samples // per_step)

    policy = DiffusionPolicy(mc).to(ctx.device)
    rows_train = np.concatenate(
        [
            np.arange(s, e)
            for s, e in zip(
                dataset.episode_starts[train_eps], dataset.episode_ends[train_eps], strict=True
            )
        ]
    )
    policy.normalizer.fit(
        dataset.states[rows_train],
        np.concatenate([dataset.actions[rows_train], dataset.stand_action[None]]),
        dataset.goals[rows_train],
        action_quantile=tc.action_quantile,
    )
    ema = EMA(policy, tc.ema_power, tc.ema_max_decay)
    optimizer = torch.optim.AdamW(
        optim_groups(policy, tc.weight_decay), lr=tc.lr, betas=tc.adam_betas
    )
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lr_lambda(warmup, total_steps))
    step, rows, elapsed_before, loss_acc = 0, [], 0.0, (0.0, 0)
    ckpt_path = out / CHECKPOINT_FILE
    if resume and ckpt_path.is_file():
        ckpt = torch.load(ckpt_path, map_location=ctx.device, weights_only=False)
        saved = ExperimentConfig.from_dict(ckpt["config"])
        if saved.model != mc:
            raise ResumeMismatch(
                f"`config` model must match the run being resumed in {out}. "
                f"Got {mc}, the run has {saved.model}."
            )
        # Another seed or validation share picks another split (held-out episodes would be
        # trained on); another global batch maps the saved step onto another place in the data;
        # the optimizer's saved state would override another lr, weight decay or betas.
        changed = [
            f"{name} {getattr(saved.train, name)} -> {getattr(tc, name)}"
            for name in RESUME_FIXED_TRAIN_FIELDS
            if getattr(saved.train, name) != getattr(tc, name)
        ]
        saved_world = len(ckpt["rng"]) if isinstance(ckpt["rng"], list) else 1
        if saved.train.batch_size * saved_world != per_step:
            changed.append(
                f"global batch {saved.train.batch_size} x {saved_world} -> "
                f"{tc.batch_size} x {ctx.world}"
            )
        if changed:
            raise ResumeMismatch(
                f"resuming {out} needs the settings it was trained with; changed: "
                f"{', '.join(changed)} (pass --out elsewhere to start a new run)."
            )
        # A run resumed on other data would silently mix two datasets under one normalizer.
        saved_data = ckpt.get("dataset_info", {}).get("fingerprint")
        if saved_data is not None and saved_data != dataset.fingerprint:
            raise ResumeMismatch(
                f"`data` must be the dataset of the run being resumed in {out}: its fingerprint "
                f"is {saved_data}, the given data's is {dataset.fingerprint}."
            )
        policy.load_state_dict(ckpt["model"])
        ema.model.load_state_dict(ckpt["ema"])
        optimizer.load_state_dict(ckpt["optimizer"])
        scheduler.load_state_dict(ckpt["lr_scheduler"])
        step, rows = int(ckpt["step"]), list(ckpt["metrics"])
        elapsed_before = float(ckpt.get("elapsed_s", 0.0))
        loss_acc = tuple(ckpt.get("loss_acc", loss_acc))
        _set_rng_state(ckpt["rng"][ctx.rank] if isinstance(ckpt["rng"], list) else ckpt["rng"])
        logger.info("resumed %s at step %d of %d", out, step, total_steps)

    info = dataset.info()
    if ctx.is_main:
        write_json(
            out / CONFIG_FILE,
            {
                **cfg.to_dict(),
                "data": str(data) if not isinstance(data, LocomotionDataset) else None,
            },
        )
        write_json(out / DATASET_FILE, info)
        write_json(out / NORMALIZER_FILE, policy.normalizer.stats())
    model: nn.Module = policy
    if ctx.world > 1:
        model = nn.parallel.DistributedDataParallel(
            policy, device_ids=[ctx.device.index] if ctx.device.type == "cuda" else None
        )

    def checkpoint() -> None:
        rng = _rng_state()
        if ctx.world > 1:
            gathered: list[Any] = [None] * ctx.world
            torch.distributed.all_gather_object(gathered, rng)
            rng = gathered
        if not ctx.is_main:
            return
        save_checkpoint(
            ckpt_path,
            {
                "config": cfg.to_dict(),
                "model": policy.state_dict(),
                "ema": ema.model.state_dict(),
                "optimizer": optimizer.state_dict(),
                "lr_scheduler": scheduler.state_dict(),
                "step": step,
                "samples_seen": step * per_step,
                "rng": rng,
                "metrics": rows,
                "dataset_info": info,
                "elapsed_s": elapsed_before + time.perf_counter() - t_start,
                "loss_acc": (loss_sum, loss_n),  # the running mean of the next metrics row
            },
        )

    logger.info(
        "training %s: %d steps x %d samples (%d windows, %d val), %d params",
        cfg.name,
        total_steps,
        per_step,
        len(train_s),
        len(val_s),
        sum(p.numel() for p in policy.parameters()),
    )
    bar = None
    if progress and ctx.is_main:
        from tqdm.auto import tqdm

        bar = tqdm(total=total_steps, initial=step, unit="step", dynamic_ncols=True)
    t_start = time.perf_counter()
    t_log, step_log, (loss_sum, loss_n) = t_start, step, loss_acc
    order_epoch, order = -1, np.empty(0, dtype=np.int64)
    end_step = (
        total_steps if stop_after_steps is None else min(total_steps, step + stop_after_steps)
    )
    try:
        while step < end_step:
            epoch, pos = divmod(step, steps_per_epoch)
            if epoch != order_epoch:
                order_epoch = epoch
                order = train_s.epoch_order(tc.seed, epoch, ctx.rank, ctx.world)
            batch = train_s.batch(
                order[pos * tc.batch_size : (pos + 1) * tc.batch_size], ctx.device
            )
            model.train()
            loss = model(batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if tc.grad_clip is not None:
                nn.utils.clip_grad_norm_(policy.parameters(), tc.grad_clip)
            optimizer.step()
            scheduler.step()
            step += 1
            ema.update(policy, step)
            loss_sum, loss_n = loss_sum + float(loss.detach()), loss_n + 1
            if bar is not None:
                bar.update(1)
                if step % 10 == 0:
                    bar.set_postfix(loss=f"{loss_sum / loss_n:.4f}")
            if step % val_every == 0 or step == total_steps:
                now = time.perf_counter()
                row = {
                    "step": step,
                    "samples": step * per_step,
                    "epoch": step / steps_per_epoch,
                    "lr": scheduler.get_last_lr()[0],
                    "train_loss": loss_sum / max(1, loss_n),
                    "samples_per_s": (step - step_log) * per_step / max(1e-9, now - t_log),
                    "elapsed_s": elapsed_before + now - t_start,
                }
                if ctx.is_main:
                    row.update(evaluate(ema.model, val_s, cfg, ctx.device))
                    rows.append(row)
                    write_metrics(out, rows, title=cfg.name)
                    logger.info("step %d %s", step, {k: round(v, 5) for k, v in row.items()})
                t_log, step_log, loss_sum, loss_n = time.perf_counter(), step, 0.0, 0
            if step % ckpt_every == 0 or step == end_step:
                checkpoint()
    except KeyboardInterrupt:
        logger.warning("interrupted at step %d; writing %s", step, ckpt_path)
        checkpoint()
        raise
    finally:
        if bar is not None:
            bar.close()
    return {
        "run_dir": str(out),
        "step": step,
        "total_steps": total_steps,
        "samples_seen": step * per_step,
        "metrics": rows[-1] if rows else {},
    }
