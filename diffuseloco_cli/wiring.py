"""Which package provides what to which: the one place the components are wired together.

`sim` evaluates policies but may not import the server or the robot client (docs/architecture.md
§2), so the policy kinds those packages provide are registered here, explicitly, by the
`diffuseloco` command before it runs a subcommand. Running from a checkout needs nothing else
(no entry points, no install metadata). Each provider is imported only when a spec asks for it,
so `diffuseloco --help` and the commands that never evaluate a checkpoint load no ONNX Runtime.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from typing import Any

from sim.evaluation.policies import register_policy_resolver, register_served_policy


def _checkpoint_in_process(path: str) -> Any:
    """`checkpoint:PATH` run by the server's own engine in this process."""
    from server.engine_policy import resolve_checkpoint

    return resolve_checkpoint(path)


def _checkpoint_served(path: str) -> AbstractContextManager[Any]:
    """`checkpoint:PATH` served by a real server process, queried over Zenoh."""
    from robot_client.remote_policy import served_checkpoint

    return served_checkpoint(path)


def register_components() -> None:
    """Register every cross-package provider (idempotent)."""
    register_policy_resolver("checkpoint", _checkpoint_in_process)
    register_served_policy("checkpoint", _checkpoint_served)
