"""The README's "Commands that produced the shipped checkpoints" make what those files record.

Each `diffuseloco collect` and `diffuseloco train` line of that block goes through the real CLI
parser and settings: the dataset fingerprint a collect line describes must be the one the checkpoint
trained on that store carries in its metadata, and the training config a train line describes (at
its last budget) the config the checkpoint records. A changed default, a renamed flag or an edited
command breaks this test before anyone spends hours collecting or training the wrong thing.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

from diffuseloco_cli.main import build_parser
from diffuseloco_cli.wiring import register_components
from protocol.settings import from_args
from trainer.cli import experiment_config
from trainer.config import ExperimentConfig
from trainer.export import read_metadata

ROOT = Path(__file__).resolve().parents[1]
SECTION = "## Commands that produced the shipped checkpoints"


def _commands_block() -> str:
    text = (ROOT / "README.md").read_text()
    assert SECTION in text, "the README lost its training-commands section"
    block = text.split(SECTION, 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    return re.sub(r"\\\n\s*", " ", block)  # one line per command


def _command_lines(block: str, command: str) -> list[list[str]]:
    """The words of each `diffuseloco COMMAND ...` line of the block, comments dropped."""
    lines = (shlex.split(line, comments=True) for line in block.splitlines())
    return [words for words in lines if words[:2] == ["diffuseloco", command]]


def _collect_fingerprints(block: str) -> dict[str, str]:
    register_components()  # `checkpoint:` handover policies, as `diffuseloco` itself does
    parser = build_parser()
    fingerprints = {}
    for words in _command_lines(block, "collect"):
        cfg = from_args(parser.parse_args(words[1:])).collect_config()
        fingerprints[cfg.out] = cfg.fingerprint()
    return fingerprints


def _trained_on(block: str) -> dict[str, str]:
    """Shipped checkpoint name -> the store its `diffuseloco train` line reads."""
    runs = re.findall(r"diffuseloco train --data (\S+) --out runs/(\S+)", block)
    return {name: data for data, name in runs}


def _train_configs(block: str) -> dict[str, dict]:
    """Shipped checkpoint name -> the config its last `diffuseloco train` line describes, with the
    block's `recipe=` and `for budget in ...` expanded as the shell would."""
    recipe = shlex.split(re.search(r'^recipe="([^"]*)"', block, re.M).group(1))
    budgets = re.search(r"^for budget in ([\d ]+); do", block, re.M).group(1).split()
    parser = build_parser()
    configs = {}
    for words in _command_lines(block, "train"):
        words = [w for word in words for w in (recipe if word == "$recipe" else [word])]
        words = [budgets[-1] if w == "$budget" else w for w in words]
        name = words[words.index("--out") + 1].removeprefix("runs/")
        configs[name] = experiment_config(from_args(parser.parse_args(words[1:]))).to_dict()
    return configs


@pytest.fixture(autouse=True)
def _no_settings_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in [n for n in os.environ if n.startswith("DIFFUSELOCO_")]:
        monkeypatch.delenv(name)


def test_readme_collect_commands_make_the_data_each_shipped_checkpoint_records() -> None:
    block = _commands_block()
    fingerprints = _collect_fingerprints(block)
    trained_on = _trained_on(block)
    assert set(trained_on) == {"go1_walk", "go1_multiskill"}, trained_on
    for name, data in trained_on.items():
        assert data in fingerprints, f"no collect command writes {data}"
        recorded = read_metadata(ROOT / "checkpoints" / f"{name}.onnx")["dataset_fingerprint"]
        assert fingerprints[data] == recorded, name
    # The 8-bit and DDIM forms are the walk's run exported again: the same data.
    walk = read_metadata(ROOT / "checkpoints" / "go1_walk.onnx")["dataset_fingerprint"]
    for form in ("go1_walk_int8", "go1_walk_ddim5"):
        assert read_metadata(ROOT / "checkpoints" / f"{form}.onnx")["dataset_fingerprint"] == walk


def test_readme_train_commands_make_the_config_each_shipped_checkpoint_records() -> None:
    configs = _train_configs(_commands_block())
    assert set(configs) == {"go1_walk", "go1_multiskill"}, configs
    for name, config in configs.items():
        recorded = read_metadata(ROOT / "checkpoints" / f"{name}.onnx")["train_config"]
        # Read back as the trainer reads a run's config: a field added since (start_expert_repeats
        # on go1_multiskill) takes its default, which is what that run trained with.
        assert config == ExperimentConfig.from_dict(recorded).to_dict(), name


def test_an_edited_command_no_longer_matches() -> None:
    # The check above can fail: one changed number in a command gives other data.
    block = _commands_block().replace("--transitions 2000000", "--transitions 2000001")
    multiskill = read_metadata(ROOT / "checkpoints" / "go1_multiskill.onnx")["dataset_fingerprint"]
    assert _collect_fingerprints(block)["data/go1_skills_v6n.zarr"] != multiskill
    block = _commands_block().replace("--start-repeats 60", "--start-repeats 61")
    recorded = read_metadata(ROOT / "checkpoints" / "go1_multiskill.onnx")["train_config"]
    edited = _train_configs(block)["go1_multiskill"]["train"]
    assert edited == ExperimentConfig.from_dict(recorded).to_dict()["train"] | {"start_repeats": 61}
