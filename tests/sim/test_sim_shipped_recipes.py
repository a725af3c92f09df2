"""The README's "Commands that produced the shipped checkpoints" make the data those files record.

Each `diffuseloco collect` line of that block goes through the real CLI parser and settings; the
dataset fingerprint it describes must be the one the checkpoint trained on that store carries in
its metadata. A changed default, a renamed flag or an edited command breaks this test before
anyone spends an hour collecting the wrong data.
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
from trainer.export import read_metadata

ROOT = Path(__file__).resolve().parents[2]
SECTION = "## Commands that produced the shipped checkpoints"


def _commands_block() -> str:
    text = (ROOT / "README.md").read_text()
    assert SECTION in text, "the README lost its training-commands section"
    block = text.split(SECTION, 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    return re.sub(r"\\\n\s*", " ", block)  # one line per command


def _collect_fingerprints(block: str) -> dict[str, str]:
    register_components()  # `checkpoint:` handover policies, as `diffuseloco` itself does
    parser = build_parser()
    fingerprints = {}
    for line in block.splitlines():
        words = shlex.split(line, comments=True)
        if words[:2] != ["diffuseloco", "collect"]:
            continue
        cfg = from_args(parser.parse_args(words[1:])).collect_config()
        fingerprints[cfg.out] = cfg.fingerprint()
    return fingerprints


def _trained_on(block: str) -> dict[str, str]:
    """Shipped checkpoint name -> the store its `diffuseloco train` line reads."""
    runs = re.findall(r"diffuseloco train --data (\S+) --out runs/(\S+)", block)
    return {name: data for data, name in runs}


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


def test_an_edited_command_no_longer_matches() -> None:
    # The check above can fail: one changed number in a command gives other data.
    block = _commands_block().replace("--transitions 2000000", "--transitions 2000001")
    multiskill = read_metadata(ROOT / "checkpoints" / "go1_multiskill.onnx")["dataset_fingerprint"]
    assert _collect_fingerprints(block)["data/go1_skills_v6n.zarr"] != multiskill
