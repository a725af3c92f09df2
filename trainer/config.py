"""Typed configs for the denoiser, the sampler and the training loop, plus the named presets.

Presets follow the paper's hyperparameter table (appendix "Hyperparameters"): `walk` (token dim
128) and `five-skill` (256), both h=8, n=4, 6 decoder layers, 8 heads, attention dropout 0.3,
K=10 DDPM steps, AdamW lr 1e-4, weight decay 1e-3. `small` fits a CPU budget and `tiny` keeps
tests fast. Baselines are variants applied on top of a base preset, written `BASE/VARIANT`
(a bare variant name means `walk/VARIANT`):

- `tf-rhc`: the same network regressing the action sequence with MSE, no diffusion;
- `ddim`: the DDPM-trained model sampled with deterministic DDIM in fewer steps (inference only);
- `no-rhc`: a single predicted action (n=1).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from protocol.spaces import (
    ACTION_DIM,
    DEFAULT_DIFFUSION_STEPS,
    DEFAULT_HISTORY,
    DEFAULT_HORIZON,
    GOAL_DIM,
    STATE_DIM,
)

Objective = Literal["diffusion", "regression"]
Sampler = Literal["ddpm", "ddim", "none"]
Prediction = Literal["epsilon", "sample"]

OBJECTIVES: tuple[str, ...] = ("diffusion", "regression")
PREDICTIONS: tuple[str, ...] = ("epsilon", "sample")
SAMPLERS: tuple[str, ...] = ("ddpm", "ddim", "none")


def _positive(name: str, value: int | float) -> None:
    if value <= 0:
        raise ValueError(f"`{name}` must be positive. Got {value!r}.")


def _fraction(name: str, value: float, *, upper_open: bool = True) -> None:
    if not (0.0 <= value < 1.0 if upper_open else 0.0 <= value <= 1.0):
        raise ValueError(f"`{name}` must lie in [0, 1). Got {value!r}.")


@dataclass
class ModelConfig:
    """The denoiser network and its diffusion schedule (paper appendix "Architecture")."""

    history: int = DEFAULT_HISTORY  # h, I/O and goal tokens
    horizon: int = DEFAULT_HORIZON  # n, predicted actions a_t .. a_{t+n-1}
    state_dim: int = STATE_DIM
    action_dim: int = ACTION_DIM
    goal_dim: int = GOAL_DIM
    d_model: int = 128  # token dim
    n_layers: int = 6  # decoder layers M
    n_heads: int = 8
    ffn_mult: int = 4  # feed-forward width = ffn_mult * d_model
    attn_dropout: float = 0.3  # dropout inside attention and feed-forward blocks
    emb_dropout: float = 0.0  # dropout on token embeddings
    objective: Objective = "diffusion"
    train_steps: int = DEFAULT_DIFFUSION_STEPS  # K of the training schedule
    beta_schedule: str = "squaredcos_cap_v2"
    sampler: Sampler = "ddpm"  # default inference sampler
    sampling_steps: int = DEFAULT_DIFFUSION_STEPS  # S (paper: S = K with DDPM)
    # What the denoiser outputs: the noise (diffusion_policy's default) or the clean action sequence.
    prediction: Prediction = "epsilon"
    clip_sample: float = 1.0  # |x0| bound of every sampling step, normalized units

    def __post_init__(self) -> None:
        if self.prediction not in PREDICTIONS:
            raise ValueError(f"`prediction` must be one of {PREDICTIONS}. Got {self.prediction!r}.")
        _positive("clip_sample", self.clip_sample)
        for name in ("history", "horizon", "state_dim", "action_dim", "goal_dim", "d_model"):
            _positive(name, getattr(self, name))
        for name in ("n_layers", "n_heads", "ffn_mult", "train_steps", "sampling_steps"):
            _positive(name, getattr(self, name))
        if self.d_model % self.n_heads:
            raise ValueError(
                f"`d_model` must be divisible by `n_heads`. Got d_model={self.d_model}, "
                f"n_heads={self.n_heads}."
            )
        _fraction("attn_dropout", self.attn_dropout)
        _fraction("emb_dropout", self.emb_dropout)
        if self.objective not in OBJECTIVES:
            raise ValueError(f"`objective` must be one of {OBJECTIVES}. Got {self.objective!r}.")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"`sampler` must be one of {SAMPLERS}. Got {self.sampler!r}.")
        if self.beta_schedule != "squaredcos_cap_v2":
            raise ValueError(
                f"`beta_schedule` must be 'squaredcos_cap_v2'. Got {self.beta_schedule!r}."
            )
        if self.objective == "regression" and self.sampler != "none":
            raise ValueError(
                f"`sampler` must be 'none' for the regression objective. Got {self.sampler!r}."
            )
        if self.objective == "diffusion" and self.sampler == "none":
            raise ValueError("`sampler` must be 'ddpm' or 'ddim' for the diffusion objective.")
        if self.sampler == "ddpm" and self.sampling_steps != self.train_steps:
            raise ValueError(
                f"`sampling_steps` must equal `train_steps` ({self.train_steps}) for DDPM. "
                f"Got {self.sampling_steps}."
            )
        if self.sampler == "ddim" and self.sampling_steps > self.train_steps:
            raise ValueError(
                f"`sampling_steps` must be <= `train_steps` ({self.train_steps}) for DDIM. "
                f"Got {self.sampling_steps}."
            )
        if self.sampler == "none" and self.sampling_steps != 1:
            raise ValueError(
                f"`sampling_steps` must be 1 without a sampler. Got {self.sampling_steps}."
            )


@dataclass
class TrainConfig:
    """The training loop: budget, optimizer, schedule, EMA, logging and checkpoints."""

    samples: int = 2_000_000  # training budget in samples (throughput is flat in batch size)
    epochs: float | None = None  # alternative budget; overrides `samples` when set
    batch_size: int = 256  # per process
    lr: float = 1e-4
    weight_decay: float = 1e-3
    adam_betas: tuple[float, float] = (0.9, 0.95)
    warmup_samples: int = 128_000  # linear warm-up, then cosine decay to zero
    grad_clip: float | None = 1.0
    ema_max_decay: float = 0.9999
    ema_power: float = 0.75  # decay = 1 - (1 + step) ** -power, capped at ema_max_decay
    val_fraction: float = 0.05  # share of episodes held out (seeded)
    val_max_samples: int = 2048
    val_every_samples: int = 100_000
    checkpoint_every_samples: int = 200_000
    seed: int = 0
    num_threads: int = 0  # 0: every available core
    # Train on the episodes of these experts only (e.g. the walking gaits); None: all of them.
    experts: tuple[str, ...] | None = None
    # Windows whose target tick is at most start_ticks after a (re)start (an episode's tick 0, or
    # the first moving goal after a stop: `trainer.dataset.ticks_since_restart`) appear
    # 1 + start_repeats times per epoch. Without it a DDPM underfits those rare windows and
    # in closed loop stays standing: a standing history then predicts standing again.
    start_ticks: int = 0
    start_repeats: int = 0
    # {expert: extra copies} for those early windows whose target row that expert acted in,
    # instead of start_repeats. The expert id only sets how often a window is drawn; the policy
    # never sees it. Lets the start mixture be reweighted where one gait's starts are underused.
    start_expert_repeats: dict[str, int] = field(default_factory=dict)
    # > 0: fit the action normalizer on these quantiles instead of min/max (see LinearNormalizer).
    action_quantile: float = 0.0

    def __post_init__(self) -> None:
        _positive("samples", self.samples)
        if self.experts is not None:
            self.experts = tuple(self.experts)
            if not self.experts or not all(isinstance(e, str) and e for e in self.experts):
                raise ValueError(f"`experts` must be non-empty expert names. Got {self.experts!r}.")
        if self.epochs is not None:
            _positive("epochs", self.epochs)
        for name in ("batch_size", "val_max_samples", "val_every_samples"):
            _positive(name, getattr(self, name))
        _positive("checkpoint_every_samples", self.checkpoint_every_samples)
        _positive("lr", self.lr)
        if self.weight_decay < 0:
            raise ValueError(f"`weight_decay` must be >= 0. Got {self.weight_decay!r}.")
        if self.warmup_samples < 0:
            raise ValueError(f"`warmup_samples` must be >= 0. Got {self.warmup_samples!r}.")
        if self.grad_clip is not None:
            _positive("grad_clip", self.grad_clip)
        if not 0.0 <= self.ema_max_decay < 1.0:
            raise ValueError(f"`ema_max_decay` must lie in [0, 1). Got {self.ema_max_decay!r}.")
        _positive("ema_power", self.ema_power)
        _fraction("val_fraction", self.val_fraction)
        if self.start_ticks < 0 or self.start_repeats < 0:
            raise ValueError(
                f"`start_ticks` and `start_repeats` must be >= 0. Got {self.start_ticks!r}, "
                f"{self.start_repeats!r}."
            )
        self.start_expert_repeats = dict(self.start_expert_repeats)
        if any(
            not isinstance(k, str)
            or not k
            or isinstance(v, bool)
            or not isinstance(v, int)
            or v < 0
            for k, v in self.start_expert_repeats.items()
        ):
            raise ValueError(
                "`start_expert_repeats` must map expert names to ints >= 0. "
                f"Got {self.start_expert_repeats!r}."
            )
        if self.start_expert_repeats and self.start_ticks == 0:
            raise ValueError("`start_expert_repeats` needs `start_ticks` > 0.")
        if not 0.0 <= self.action_quantile < 0.5:
            raise ValueError(
                f"`action_quantile` must lie in [0, 0.5). Got {self.action_quantile!r}."
            )
        if self.num_threads < 0:
            raise ValueError(f"`num_threads` must be >= 0. Got {self.num_threads!r}.")
        self.adam_betas = tuple(self.adam_betas)  # JSON round trips give lists


@dataclass
class ExperimentConfig:
    """One named training setup: the network and the loop."""

    name: str
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentConfig:
        model = ModelConfig(**data.get("model", {}))
        train_fields = dict(data.get("train", {}))
        if "adam_betas" in train_fields:
            train_fields["adam_betas"] = tuple(train_fields["adam_betas"])
        return cls(name=str(data["name"]), model=model, train=TrainConfig(**train_fields))


def _walk() -> ExperimentConfig:
    return ExperimentConfig(name="walk", model=ModelConfig(d_model=128, n_layers=6, n_heads=8))


def _five_skill() -> ExperimentConfig:
    return ExperimentConfig(
        name="five-skill", model=ModelConfig(d_model=256, n_layers=6, n_heads=8)
    )


def _small() -> ExperimentConfig:
    return ExperimentConfig(name="small", model=ModelConfig(d_model=64, n_layers=4, n_heads=4))


def _tiny() -> ExperimentConfig:
    return ExperimentConfig(
        name="tiny",
        model=ModelConfig(d_model=32, n_layers=2, n_heads=4, attn_dropout=0.1),
        train=TrainConfig(
            samples=4096,
            batch_size=64,
            lr=1e-3,
            warmup_samples=256,
            val_max_samples=256,
            val_every_samples=1024,
            checkpoint_every_samples=1024,
        ),
    )


BASE_CONFIGS: dict[str, Callable[[], ExperimentConfig]] = {
    "walk": _walk,
    "five-skill": _five_skill,
    "small": _small,
    "tiny": _tiny,
}


def _tf_rhc(model: ModelConfig) -> ModelConfig:
    return dataclasses.replace(model, objective="regression", sampler="none", sampling_steps=1)


def _ddim(model: ModelConfig) -> ModelConfig:
    return dataclasses.replace(model, sampler="ddim", sampling_steps=5)


def _no_rhc(model: ModelConfig) -> ModelConfig:
    return dataclasses.replace(model, horizon=1)


VARIANTS: dict[str, Callable[[ModelConfig], ModelConfig]] = {
    "tf-rhc": _tf_rhc,
    "ddim": _ddim,
    "no-rhc": _no_rhc,
}


def config_names() -> list[str]:
    """Every accepted preset name, bases first."""
    names = list(BASE_CONFIGS)
    names += list(VARIANTS)
    names += [f"{b}/{v}" for b in BASE_CONFIGS for v in VARIANTS]
    return names


def get_config(name: str) -> ExperimentConfig:
    """Build a fresh preset: `walk`, `small/tf-rhc`, `ddim` (= `walk/ddim`) and so on."""
    base_name, _, variant_name = name.partition("/")
    if not variant_name and base_name in VARIANTS:
        base_name, variant_name = "walk", base_name
    if base_name not in BASE_CONFIGS:
        raise ValueError(f"`config` must be one of {config_names()}. Got {name!r}.")
    cfg = BASE_CONFIGS[base_name]()
    if variant_name:
        if variant_name not in VARIANTS:
            raise ValueError(f"`config` variant must be one of {list(VARIANTS)}. Got {name!r}.")
        cfg.model = VARIANTS[variant_name](cfg.model)
        cfg.name = f"{base_name}/{variant_name}"
    return cfg
