"""What can be evaluated, and how a `--policy` spec string becomes one.

Two kinds: an `Expert` (acts on the true state with no delay) and a `SequencePolicy` (acts on the
proprioceptive history and is run with the paper's one-tick delay). Other packages add spec prefixes
with `register_policy_resolver("checkpoint", fn)`; `expert:NAME` is built in.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from sim.experts.base import Expert


@runtime_checkable
class SequencePolicy(Protocol):
    """A receding-horizon policy over I/O tokens (s_k, a_{k-1}) and goals."""

    history: int  # h
    horizon: int  # n

    def __call__(
        self, states: np.ndarray, prev_actions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """(h, 30), (h, 12), (h, 3) -> the next n actions (n, 12)."""
        ...

    def reset(self) -> None: ...


@runtime_checkable
class ServedPolicy(SequencePolicy, Protocol):
    """A `SequencePolicy` answered by a server over the wire (`--via zenoh`, e.g. robot_client's
    `RemotePolicy`): what the evaluation reports about the serving besides the trials."""

    checkpoint_ids: set[str]  # every checkpoint that answered
    round_trip_ms: list[float]  # one per call, in call order


Policy = Expert | SequencePolicy
Resolver = Callable[[str], Policy]
_RESOLVERS: dict[str, Resolver] = {}


def register_policy_resolver(prefix: str, fn: Resolver) -> None:
    """Make `PREFIX:REST` specs resolve through fn(REST)."""
    if not prefix or ":" in prefix:
        raise ValueError(f"`prefix` must be a non-empty word without ':'. Got {prefix!r}.")
    _RESOLVERS[prefix] = fn


def registered_prefixes() -> tuple[str, ...]:
    return tuple(sorted(_RESOLVERS))


ENTRY_POINT_GROUP = "diffuseloco.policies"  # PREFIX = "module:resolver" in a package's metadata
SERVED_ENTRY_POINT_GROUP = "diffuseloco.served_policies"  # PREFIX = "module:context manager"


def _entry_point(group: str, prefix: str):
    from importlib.metadata import entry_points

    for ep in entry_points(group=group):
        if ep.name == prefix:
            return ep.load()
    return None


def resolve_policy(spec: str) -> Policy:
    """`expert:trot` -> a fresh trot expert; other prefixes through their registered resolvers or
    a `diffuseloco.policies` entry point (how packages sim cannot import contribute policies)."""
    prefix, sep, rest = spec.partition(":")
    if sep and prefix not in _RESOLVERS:
        found = _entry_point(ENTRY_POINT_GROUP, prefix)
        if found is not None:
            register_policy_resolver(prefix, found)
    if not sep or prefix not in _RESOLVERS:
        raise ValueError(
            f"`policy` must be PREFIX:VALUE with PREFIX in {list(registered_prefixes())}. Got {spec!r}."
        )
    return _RESOLVERS[prefix](rest)


def served_policy(spec: str):
    """`checkpoint:PATH` served by a real server: a context manager yielding a SequencePolicy that
    queries it (the `diffuseloco.served_policies` entry point, e.g. robot_client's Zenoh client)."""
    prefix, sep, rest = spec.partition(":")
    factory = _entry_point(SERVED_ENTRY_POINT_GROUP, prefix) if sep else None
    if factory is None:
        raise ValueError(
            f"`--via zenoh` needs a served policy spec such as checkpoint:PATH. Got {spec!r}."
        )
    return factory(rest)


def is_expert(policy: Policy) -> bool:
    return hasattr(policy, "act") and hasattr(policy, "goal_range")


def _resolve_expert(name: str) -> Expert:
    from sim.experts import EXPERTS

    if name not in EXPERTS:
        raise ValueError(f"`policy` expert must be one of {sorted(EXPERTS)}. Got {name!r}.")
    return EXPERTS[name]()


register_policy_resolver("expert", _resolve_expert)
