"""Fixtures shared by every test folder: free loopback ports and Zenoh configs with scouting off."""

from __future__ import annotations

import socket

import pytest

from protocol.session import ZenohConfig


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture
def zenoh_endpoint() -> str:
    """A fresh loopback TCP endpoint for one test's Zenoh network."""
    return f"tcp/127.0.0.1:{free_tcp_port()}"


@pytest.fixture
def zenoh_listener(zenoh_endpoint: str) -> ZenohConfig:
    """Config for the session that listens (e.g. the server): peer mode, multicast scouting off."""
    return ZenohConfig(mode="peer", listen=(zenoh_endpoint,))


@pytest.fixture
def zenoh_connector(zenoh_endpoint: str) -> ZenohConfig:
    """Config for a session that connects to the listener (e.g. a robot)."""
    return ZenohConfig(mode="peer", connect=(zenoh_endpoint,))
