"""The checkpoint-metadata type: the shipped documents round-trip unchanged, bad ones are refused
naming the key, undeclared keys are kept verbatim."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from protocol.checkpoint_metadata import (
    CHECKPOINT_METADATA_KEYS,
    CheckpointMetadata,
    CheckpointMetadataError,
)
from protocol.spaces import ONNX_METADATA_KEY
from server.metadata import read_metadata_props
from tests.support.onnx_models import default_metadata

SHIPPED = sorted((Path(__file__).resolve().parents[2] / "checkpoints").glob("*.onnx"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_metadata_round_trips_byte_for_byte(path: Path) -> None:
    raw = read_metadata_props(path.read_bytes())[ONNX_METADATA_KEY]
    meta = CheckpointMetadata.from_json(raw)
    assert meta.to_json() == raw
    assert meta.extra == {}  # every key the shipped files hold is declared


def test_required_keys_are_the_documented_sixteen() -> None:
    assert CHECKPOINT_METADATA_KEYS[:3] == ("format_version", "protocol_version", "state_dim")
    assert len(CHECKPOINT_METADATA_KEYS) == 16 and "dataset_fingerprint" in CHECKPOINT_METADATA_KEYS


def test_undeclared_keys_are_kept_verbatim_and_not_interpreted() -> None:
    doc = {**default_metadata(), "from_a_newer_exporter": {"b": 1, "a": [2]}}
    meta = CheckpointMetadata.from_dict(doc)
    assert meta.extra == {"from_a_newer_exporter": {"b": 1, "a": [2]}}
    assert meta.to_dict() == json.loads(json.dumps(doc, sort_keys=True))


def test_typed_fields_are_normalized() -> None:
    meta = CheckpointMetadata.from_dict({**default_metadata(), "stand_action": [0] * 12})
    assert meta.goal_ranges["vx"] == (-0.5, 1.0) and meta.stand_action == (0,) * 12
    assert meta.default_goal == {"vx": 0.0, "yaw_rate": 0.0, "height": 0.27}


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"format_version": 2}, "`format_version` must be 1"),
        ({"train_steps": 0}, "`train_steps`"),
        ({"pd_gains": {"kp": 60.0}}, "`pd_gains`"),
        ({"pd_gains": [60.0, 1.5]}, "`pd_gains`"),
        ({"goal_ranges": {"vx": [0, 5], "yaw_rate": [0, 1], "height": [0.2, 0.3]}}, "limits"),
        ({"stand_action": [0.0] * 11}, "`stand_action`"),
        ({"goal_fields": ["vx", "height", "yaw_rate"]}, "`goal_fields`"),
        ({"trained_gaits": "trot"}, "`trained_gaits`"),
        ({"inference_graph": "magic"}, "`inference_graph`"),
        ({"weights": "int4"}, "`weights`"),
        ({"fused_parity_max_abs": float("nan")}, "`fused_parity_max_abs`"),
        ({"dataset_fingerprint": 7}, "`dataset_fingerprint`"),
        ({"train_config": []}, "`train_config`"),
        ({"extra": {}}, "reserved"),
        ({"pd_gains": {"kp": 10**400, "kd": 1.5}}, "`pd_gains`"),  # beyond float: no OverflowError
        ({"train_config": {"a": json.loads("[" * 40 + "]" * 40)}}, "nested deeper"),
    ],
)
def test_bad_documents_name_the_key(change: dict, needle: str) -> None:
    with pytest.raises(CheckpointMetadataError) as info:
        CheckpointMetadata.from_dict({**default_metadata(), **change})
    assert needle in str(info.value)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("{", "not valid JSON"),
        ("[1]", "JSON object"),
        ("{}", "missing keys"),
        ('{"a":' * 200_000, "not valid JSON"),  # deep enough to overflow the parser's stack
    ],
)
def test_bad_json(text: str, needle: str) -> None:
    with pytest.raises(CheckpointMetadataError, match=needle):
        CheckpointMetadata.from_json(text)
