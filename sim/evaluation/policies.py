"""What can be evaluated, and how a `--policy` spec string becomes one.

Two kinds: an `Expert` (acts on the true state with no delay) and a `SequencePolicy` (acts on the
proprioceptive history and is run with the paper's one-tick delay). `expert:NAME` is built in;
packages sim cannot import add prefixes with `register_policy_resolver` and
`register_served_policy`, called in one place, `diffuseloco_cli.wiring`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Protocol, TypeAlias, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # the experts import mujoco; the `diffuseloco` command registers here first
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

    def reset(self, seed: int | None = None) -> None:
        """Start a trial. `seed`, the trial's env seed, keys the policy's own randomness (a
        diffusion policy's sampling noise) for the trial, so a trial's draws depend on its seed
        alone, not on the trials before it; None keeps one stream going across trials."""
        ...


@runtime_checkable
class ServedPolicy(SequencePolicy, Protocol):
    """A `SequencePolicy` answered by a server over the wire (`--via zenoh`, e.g. robot_client's
    `RemotePolicy`): what the evaluation reports about the serving besides the trials."""

    checkpoint_ids: set[str]  # every checkpoint that answered
    round_trip_ms: list[float]  # one per call, in call order


Policy: TypeAlias = "Expert | SequencePolicy"
Resolver = Callable[[str], Policy]
_RESOLVERS: dict[str, Resolver] = {}


def register_policy_resolver(prefix: str, fn: Resolver) -> None:
    """Make `PREFIX:REST` specs resolve through fn(REST)."""
    if not prefix or ":" in prefix:
        raise ValueError(f"`prefix` must be a non-empty word without ':'. Got {prefix!r}.")
    _RESOLVERS[prefix] = fn


def registered_prefixes() -> tuple[str, ...]:
    return tuple(sorted(_RESOLVERS))


def resolve_policy(spec: str) -> Policy:
    """`expert:trot` -> a fresh trot expert; other prefixes through their registered resolvers
    (`diffuseloco_cli.wiring` registers the ones from packages sim cannot import)."""
    return policy_factory(spec)()


def policy_factory(spec: str) -> Callable[[], Policy]:
    """What builds `spec`'s policy, without building it: its registered resolver bound to the
    spec's value. It pickles (the resolvers are module functions), so a spawned worker process,
    whose registry is empty, can build the policy itself (`diffuseloco collect --handover-policy`)."""
    prefix, sep, rest = spec.partition(":")
    if not sep or prefix not in _RESOLVERS:
        raise ValueError(
            f"`policy` must be PREFIX:VALUE with PREFIX in {list(registered_prefixes())}. Got {spec!r}."
        )
    return functools.partial(_RESOLVERS[prefix], rest)


ServedFactory = Callable[[str], AbstractContextManager[SequencePolicy]]
_SERVED: dict[str, ServedFactory] = {}


def register_served_policy(prefix: str, factory: ServedFactory) -> None:
    """Make `PREFIX:REST` specs servable: factory(REST) is a context manager that starts a real
    server and yields a SequencePolicy querying it (`diffuseloco eval --via zenoh`)."""
    if not prefix or ":" in prefix:
        raise ValueError(f"`prefix` must be a non-empty word without ':'. Got {prefix!r}.")
    _SERVED[prefix] = factory


def served_policy(spec: str) -> AbstractContextManager[SequencePolicy]:
    """`checkpoint:PATH` served by a real server, through its registered factory."""
    prefix, sep, rest = spec.partition(":")
    if not sep or prefix not in _SERVED:
        raise ValueError(
            f"`--via zenoh` needs a served policy spec PREFIX:VALUE with PREFIX in "
            f"{sorted(_SERVED)}. Got {spec!r}."
        )
    return _SERVED[prefix](rest)


def is_expert(policy: Policy) -> bool:
    return hasattr(policy, "act") and hasattr(policy, "goal_range")


def _resolve_expert(name: str) -> Expert:
    from sim.experts import EXPERTS

    if name not in EXPERTS:
        raise ValueError(f"`policy` expert must be one of {sorted(EXPERTS)}. Got {name!r}.")
    return EXPERTS[name]()


register_policy_resolver("expert", _resolve_expert)
