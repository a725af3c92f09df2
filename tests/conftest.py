"""Fixtures shared by every test folder: free loopback ports, Zenoh configs with scouting off, and
a robot-side session. Shared helpers (not fixtures) live in tests/support."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from protocol.session import ZenohConfig, open_session
from server.process import free_port


@pytest.fixture
def zenoh_endpoint() -> str:
    """A fresh loopback TCP endpoint for one test's Zenoh network."""
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def zenoh_listener(zenoh_endpoint: str) -> ZenohConfig:
    """Config for the session that listens (e.g. the server): peer mode, multicast scouting off."""
    return ZenohConfig(mode="peer", listen=(zenoh_endpoint,))


@pytest.fixture
def zenoh_connector(zenoh_endpoint: str) -> ZenohConfig:
    """Config for a session that connects to the listener (e.g. a robot)."""
    return ZenohConfig(mode="peer", connect=(zenoh_endpoint,))


@pytest.fixture
def robot_session(zenoh_connector: ZenohConfig) -> Iterator[Any]:
    """A robot-side Zenoh session connected to the test's endpoint."""
    with open_session(zenoh_connector) as session:
        yield session
