"""A checkpoint's metadata document: the one definition of every key, torch-free (docs/architecture.md §6).

The exporter (`trainer.export`) builds a `CheckpointMetadata` and writes `to_json()` under
`metadata_props[spaces.ONNX_METADATA_KEY]`; the server (`server.metadata`) reads it back with
`from_json`. Both sides run the same checks, so a checkpoint the server would refuse fails at export.

Keys this type does not declare (none in the shipped checkpoints; possible in files from other
exporter versions) are tolerated: kept verbatim in `extra`, so `to_dict()` returns the document as
the file holds it (the control surface and the wire show it unchanged), and never interpreted.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from protocol import go1, spaces
from protocol.codec import MAX_HISTORY
from protocol.version import PROTOCOL_VERSION

FORMAT_VERSION = 1
SAMPLERS: tuple[str, ...] = ("ddpm", "ddim", "none")
INFERENCE_GRAPHS: tuple[str, ...] = ("fused", "traced")
# int8: 8-bit per-step weights (MatMulNBits); int8dyn: 8-bit activations and weights
# (DynamicQuantizeLinear + MatMulInteger, per-channel s8 weights). Both lossy.
WEIGHT_FORMS: tuple[str, ...] = ("fp32", "int8", "int8dyn")
MAX_SAMPLING_STEPS = 10_000
# Deepest nesting a document may have (the exporter writes 3 levels). Deeper ones are hostile: they
# pass the per-key checks but break the JSON serializers of the control surface.
MAX_METADATA_DEPTH = 16


class CheckpointMetadataError(ValueError):
    """A metadata document the server would refuse; the message names the key."""


def _is_number(value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond the float range
        return False


def _depth(doc: Any) -> int:
    """Nesting depth of a decoded JSON value (a scalar is 0), without recursion."""
    deepest, stack = 0, [(doc, 0)]
    while stack:
        value, level = stack.pop()
        children = value.values() if isinstance(value, Mapping) else value
        if isinstance(value, Mapping | list | tuple):
            deepest = max(deepest, level + 1)
            stack.extend((child, level + 1) for child in children)
    return deepest


@dataclass(frozen=True)
class CheckpointMetadata:
    """The JSON document of one checkpoint. Validated when built; raises CheckpointMetadataError."""

    format_version: int
    protocol_version: int
    state_dim: int
    action_dim: int
    goal_dim: int
    history: int  # h
    horizon: int  # n
    sampler: str  # one of SAMPLERS
    sampling_steps: int  # S, the noise input's second axis
    train_steps: int  # K of the training schedule
    goal_ranges: Mapping[str, tuple[float, float]]  # per GOAL_FIELDS name: (lo, hi)
    action_mode: str  # spaces.ACTION_MODE
    pd_gains: Mapping[str, float]  # {"kp": N·m/rad, "kd": N·m·s/rad}
    default_goal: Mapping[str, float]  # a stand-in-place goal inside goal_ranges
    train_config: Mapping[str, Any]
    dataset_fingerprint: str
    # Written by every current export; optional so older files still load.
    name: str | None = None
    created: str | None = None  # ISO 8601, UTC
    goal_fields: tuple[str, ...] | None = None  # spaces.GOAL_FIELDS
    stand_action: tuple[float, ...] | None = None  # a_{-1}, rad (ACTION_DIM,)
    trained_gaits: tuple[str, ...] | None = None  # the experts whose gaits the model saw
    inference_graph: str | None = None  # one of INFERENCE_GRAPHS
    weights: str | None = None  # one of WEIGHT_FORMS
    fused_parity_max_abs: float | None = None  # max |fused graph - policy.sample|, raw units
    weights_parity_max_abs: float | None = None  # the same for int8 / int8dyn weights
    extra: Mapping[str, Any] = field(default_factory=dict)  # undeclared keys, kept verbatim

    def __post_init__(self) -> None:
        if self.format_version != FORMAT_VERSION:
            raise CheckpointMetadataError(
                f"metadata `format_version` must be {FORMAT_VERSION}. Got {self.format_version!r:.20}."
            )
        if self.protocol_version != PROTOCOL_VERSION:
            raise CheckpointMetadataError(
                f"metadata `protocol_version` must be {PROTOCOL_VERSION}. Got {self.protocol_version!r:.20}."
            )
        for key, want in (
            ("state_dim", spaces.STATE_DIM),
            ("action_dim", spaces.ACTION_DIM),
            ("goal_dim", spaces.GOAL_DIM),
        ):
            if getattr(self, key) != want:
                raise CheckpointMetadataError(
                    f"metadata `{key}` must be {want}. Got {getattr(self, key)!r:.20}."
                )
        check_history(self.history)
        self._int("horizon", 1, MAX_HISTORY)
        self._int("sampling_steps", 1, MAX_SAMPLING_STEPS)
        self._int("train_steps", 1, MAX_SAMPLING_STEPS)
        self._choice("sampler", SAMPLERS)
        if self.action_mode != spaces.ACTION_MODE:
            raise CheckpointMetadataError(
                f"metadata `action_mode` must be {spaces.ACTION_MODE!r}. Got {self.action_mode!r:.40}."
            )
        ranges = check_goal_ranges(self.goal_ranges)
        object.__setattr__(self, "goal_ranges", ranges)
        object.__setattr__(self, "default_goal", _default_goal(self.default_goal, ranges))
        object.__setattr__(self, "pd_gains", _pd_gains(self.pd_gains))
        if not isinstance(self.train_config, Mapping):
            raise CheckpointMetadataError(
                f"metadata `train_config` must be an object. Got {self.train_config!r:.40}."
            )
        for key in ("dataset_fingerprint", "name", "created"):
            value = getattr(self, key)
            if not isinstance(value, str) and (key == "dataset_fingerprint" or value is not None):
                raise CheckpointMetadataError(
                    f"metadata `{key}` must be a string. Got {value!r:.40}."
                )
        self._optional_sequences()
        self._choice("inference_graph", INFERENCE_GRAPHS, optional=True)
        self._choice("weights", WEIGHT_FORMS, optional=True)
        for key in ("fused_parity_max_abs", "weights_parity_max_abs"):
            value = getattr(self, key)
            if value is not None and not (_is_number(value) and value >= 0):
                raise CheckpointMetadataError(
                    f"metadata `{key}` must be a number >= 0. Got {value!r:.20}."
                )
        if not isinstance(self.extra, Mapping):
            raise CheckpointMetadataError("metadata `extra` must be a mapping")
        declared = set(self.extra) & {f.name for f in dataclasses.fields(self)}
        if declared:
            raise CheckpointMetadataError(
                f"metadata `extra` repeats declared keys {sorted(declared)}"
            )

    def _int(self, key: str, lo: int, hi: int) -> None:
        _check_int(key, getattr(self, key), lo, hi)

    def _choice(self, key: str, choices: tuple[str, ...], *, optional: bool = False) -> None:
        value = getattr(self, key)
        if optional and value is None:
            return
        if value not in choices:
            raise CheckpointMetadataError(
                f"metadata `{key}` must be one of {list(choices)}. Got {value!r:.40}."
            )

    def _optional_sequences(self) -> None:
        if self.goal_fields is not None:
            if not isinstance(self.goal_fields, list | tuple) or tuple(self.goal_fields) != (
                spaces.GOAL_FIELDS
            ):
                raise CheckpointMetadataError(
                    f"metadata `goal_fields` must be {list(spaces.GOAL_FIELDS)}. "
                    f"Got {self.goal_fields!r:.60}."
                )
            object.__setattr__(self, "goal_fields", tuple(self.goal_fields))
        if self.stand_action is not None:
            ok = (
                isinstance(self.stand_action, list | tuple)
                and len(self.stand_action) == spaces.ACTION_DIM
                and all(_is_number(v) for v in self.stand_action)
            )
            if not ok:
                raise CheckpointMetadataError(
                    f"metadata `stand_action` must be {spaces.ACTION_DIM} finite numbers. "
                    f"Got {self.stand_action!r:.60}."
                )
            object.__setattr__(self, "stand_action", tuple(self.stand_action))
        if self.trained_gaits is not None:
            if not isinstance(self.trained_gaits, list | tuple) or not all(
                isinstance(g, str) for g in self.trained_gaits
            ):
                raise CheckpointMetadataError(
                    f"metadata `trained_gaits` must be a list of names. Got {self.trained_gaits!r:.60}."
                )
            object.__setattr__(self, "trained_gaits", tuple(self.trained_gaits))

    # Conversions ---------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, doc: Any) -> CheckpointMetadata:
        """Build from a decoded JSON document; undeclared keys go to `extra`."""
        if not isinstance(doc, Mapping):
            raise CheckpointMetadataError("metadata must be a JSON object")
        if "extra" in doc:
            raise CheckpointMetadataError("metadata key `extra` is reserved")
        if _depth(doc) > MAX_METADATA_DEPTH:
            raise CheckpointMetadataError(
                f"metadata is nested deeper than {MAX_METADATA_DEPTH} levels"
            )
        fields = {f.name for f in dataclasses.fields(cls) if f.name != "extra"}
        missing = [k for k in CHECKPOINT_METADATA_KEYS if k not in doc]
        if missing:
            raise CheckpointMetadataError(f"metadata is missing keys {missing}")
        known = {k: v for k, v in doc.items() if k in fields}
        extra = {k: v for k, v in doc.items() if k not in fields}
        return cls(**known, extra=extra)

    @classmethod
    def from_json(cls, text: str) -> CheckpointMetadata:
        try:
            doc = json.loads(text)
        except (ValueError, RecursionError) as exc:  # RecursionError: hostile nesting
            raise CheckpointMetadataError(f"metadata is not valid JSON: {exc!s:.200}") from exc
        return cls.from_dict(doc)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document as the file holds it (keys sorted at every level, lists for tuples);
        unset optional keys are left out."""
        return json.loads(self.to_json())

    def to_json(self) -> str:
        doc: dict[str, Any] = dict(self.extra)
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name != "extra" and value is not None:
                doc[f.name] = value
        return json.dumps(doc, sort_keys=True)


# The keys every metadata document must hold (the fields without a default), in field order.
CHECKPOINT_METADATA_KEYS: tuple[str, ...] = tuple(
    f.name
    for f in dataclasses.fields(CheckpointMetadata)
    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
)


def _check_int(key: str, value: Any, lo: int, hi: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise CheckpointMetadataError(
            f"metadata `{key}` must be an integer in [{lo}, {hi}]. Got {value!r:.40}."
        )
    return value


def check_history(value: Any) -> int:
    """`history` (h) as the format allows it; also what a robot applies from a checkpoint's info."""
    return _check_int("history", value, 1, MAX_HISTORY)


def check_goal_ranges(ranges: Any) -> dict[str, tuple[float, float]]:
    """`goal_ranges` as floats, within the protocol's sanity limits; also the robot's goal gate."""
    if not isinstance(ranges, Mapping) or set(ranges) != set(spaces.GOAL_FIELDS):
        raise CheckpointMetadataError(
            f"metadata `goal_ranges` must have exactly {list(spaces.GOAL_FIELDS)}. Got {ranges!r:.80}."
        )
    out: dict[str, tuple[float, float]] = {}
    for name in spaces.GOAL_FIELDS:
        pair = ranges[name]
        ok = isinstance(pair, list | tuple) and len(pair) == 2 and all(_is_number(v) for v in pair)
        if not ok or not pair[0] <= pair[1]:
            raise CheckpointMetadataError(
                f"metadata `goal_ranges.{name}` must be [lo, hi]. Got {pair!r:.40}."
            )
        sane_lo, sane_hi = go1.GOAL_SANITY_LIMITS[name]
        if pair[0] < sane_lo or pair[1] > sane_hi:
            raise CheckpointMetadataError(
                f"metadata `goal_ranges.{name}` {list(pair)} exceeds the protocol limits "
                f"[{sane_lo}, {sane_hi}]."
            )
        out[name] = (float(pair[0]), float(pair[1]))
    return out


def _default_goal(default: Any, ranges: dict[str, tuple[float, float]]) -> dict[str, float]:
    if not isinstance(default, Mapping) or set(default) != set(spaces.GOAL_FIELDS):
        raise CheckpointMetadataError(
            f"metadata `default_goal` must have {list(spaces.GOAL_FIELDS)}."
        )
    for name, (lo, hi) in ranges.items():
        value = default[name]
        if not _is_number(value) or not lo <= value <= hi:
            raise CheckpointMetadataError(
                f"metadata `default_goal.{name}` must lie in goal_ranges [{lo}, {hi}]. Got {value!r:.20}."
            )
    return {name: float(default[name]) for name in spaces.GOAL_FIELDS}


def _pd_gains(gains: Any) -> dict[str, float]:
    ok = (
        isinstance(gains, Mapping)
        and set(gains) == {"kp", "kd"}
        and all(_is_number(v) and v >= 0 for v in gains.values())
    )
    if not ok:
        raise CheckpointMetadataError(
            f'metadata `pd_gains` must be {{"kp": >= 0, "kd": >= 0}}. Got {gains!r:.60}.'
        )
    return {"kp": float(gains["kp"]), "kd": float(gains["kd"])}
