"""Fixtures shared by every test folder: free loopback ports and Zenoh configs with scouting off."""

from __future__ import annotations

import pytest

from protocol.session import ZenohConfig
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
