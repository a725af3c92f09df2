"""Config presets and validation messages."""

from __future__ import annotations

import json

import pytest

from trainer.config import ExperimentConfig, ModelConfig, TrainConfig, config_names, get_config


@pytest.mark.parametrize("name", config_names())
def test_every_preset_builds_and_round_trips(name: str) -> None:
    cfg = get_config(name)
    assert ExperimentConfig.from_dict(cfg.to_dict()) == cfg


def test_paper_sizes() -> None:
    walk = get_config("walk").model
    assert (walk.history, walk.horizon, walk.d_model, walk.n_layers, walk.n_heads) == (
        8,
        4,
        128,
        6,
        8,
    )
    assert walk.attn_dropout == 0.3 and walk.train_steps == 10 and walk.sampler == "ddpm"
    assert get_config("five-skill").model.d_model == 256
    assert get_config("tf-rhc").model.objective == "regression"
    assert get_config("small/ddim").model.sampling_steps == 5
    assert get_config("no-rhc").model.horizon == 1


def test_errors_name_the_field_and_value() -> None:
    with pytest.raises(ValueError, match=r"`d_model`.*d_model=30, n_heads=8"):
        ModelConfig(d_model=30)
    with pytest.raises(ValueError, match=r"`batch_size`.*-1"):
        TrainConfig(batch_size=-1)
    with pytest.raises(ValueError, match=r"`sampling_steps`.*DDPM"):
        ModelConfig(sampling_steps=5)
    with pytest.raises(ValueError, match=r"`config`.*'huge'"):
        get_config("huge")


def test_start_expert_repeats_are_checked_and_round_trip() -> None:
    with pytest.raises(ValueError, match=r"`start_expert_repeats`.*'pace': -1"):
        TrainConfig(start_ticks=3, start_expert_repeats={"pace": -1})
    with pytest.raises(ValueError, match=r"`start_expert_repeats` needs `start_ticks`"):
        TrainConfig(start_expert_repeats={"pace": 10})
    cfg = get_config("small")
    cfg.train = TrainConfig(start_ticks=3, start_repeats=60, start_expert_repeats={"pace": 150})
    again = ExperimentConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert again.train.start_expert_repeats == {"pace": 150}
