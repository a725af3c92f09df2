"""Which servers a robot takes inference replies from.

A reply (or error reply) names the `server_id` that produced it. The robot accepts it only from
a server it trusts: the ids configured in `trusted_servers`, or, when none are configured, the
ids that hold a server liveliness token (`<prefix>/alive/server/<id>`) right now. With the
deployment's access control only the server's credentials may declare those tokens and the
inference queryable, so a peer that answers queries under an invented id is ignored.
"""

from __future__ import annotations

import threading
from typing import Any

from protocol.errors import ProtocolError
from protocol.keys import KeySpace, validate_id


class ServerTrust:
    """Trusted server ids: fixed, or followed from liveliness tokens."""

    def __init__(self, configured: tuple[str, ...] = ()) -> None:
        self.configured = frozenset(configured)
        self._alive: set[str] = set()
        self._lock = threading.Lock()

    def trusts(self, server_id: str) -> bool:
        if self.configured:
            return server_id in self.configured
        with self._lock:
            return server_id in self._alive

    def note(self, server_id: str, alive: bool) -> None:
        with self._lock:
            if alive:
                self._alive.add(server_id)
            else:
                self._alive.discard(server_id)

    def follow(self, session: Any, keys: KeySpace) -> Any:
        """Declare the liveliness subscriber (with the tokens already out); returns it."""
        import zenoh

        prefix = keys.servers_alive()[: -len("*")]

        def on_sample(sample: Any) -> None:
            key = str(sample.key_expr)
            try:
                server_id = validate_id(key[len(prefix) :], "server_id")
            except ProtocolError:
                return
            self.note(server_id, sample.kind == zenoh.SampleKind.PUT)

        return session.liveliness().declare_subscriber(
            keys.servers_alive(), on_sample, history=True
        )
