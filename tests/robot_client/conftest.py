"""Fixtures of the robot-client tests: a scripted stand-in for the policy server
(`tests/support/scripted_policy.py`) on the test's Zenoh endpoint."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from protocol.session import ZenohConfig
from tests.support.scripted_policy import ScriptedPolicy


@pytest.fixture
def scripted_policy(zenoh_listener: ZenohConfig) -> Iterator[Callable[..., ScriptedPolicy]]:
    """Factory: `scripted_policy(script=..., horizon=...)` starts one on the test's listener endpoint."""
    made: list[ScriptedPolicy] = []

    def make(**kwargs) -> ScriptedPolicy:
        policy = ScriptedPolicy(zenoh_listener, **kwargs)
        made.append(policy)
        return policy

    yield make
    for policy in made:
        policy.close()
