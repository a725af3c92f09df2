"""Open Zenoh sessions from a typed config. zenoh is imported lazily: protocol stays light.

    with open_session(ZenohConfig(mode="peer", listen=("tcp/127.0.0.1:7447",))) as session:
        ...

Security (TLS endpoints, user/password, access control) is zenoh's own: point `config_file` at a
zenoh JSON5 file (see deploy/zenoh/); the flags here are applied on top of it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Literal

from pydantic import Field, model_validator

from protocol.keys import DEFAULT_PREFIX, KeySpace
from protocol.settings import Settings

ZENOH_MODES = ("peer", "client", "router")
LOOPBACK_LISTEN = "tcp/127.0.0.1:0"  # a peer's listener when none is given


@dataclass(frozen=True)
class ZenohConfig:
    """How to join the Zenoh network. Defaults: a peer with multicast scouting off."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    multicast_scouting: bool = False
    config_file: str | None = None
    # Extra `insert_json5` overrides: key path -> JSON value (e.g. {"timestamping/enabled": true}).
    overrides: dict[str, Any] = field(default_factory=dict)
    # First and longest wait (ms) between attempts to re-open a lost `connect` link. Zenoh's own
    # defaults (1 s, doubling to 4 s) keep a robot in SAFE for up to 4 s after its server is
    # back; an attempt costs one TCP SYN. A `config_file` keeps its own `connect/retry`.
    connect_retry_ms: tuple[int, int] = (100, 500)

    def __post_init__(self) -> None:
        if self.mode not in ZENOH_MODES:
            raise ValueError(f"`mode` must be one of {ZENOH_MODES}. Got {self.mode!r}.")
        for name in ("connect", "listen"):
            for endpoint in getattr(self, name):
                if not isinstance(endpoint, str) or "/" not in endpoint:
                    raise ValueError(
                        f"`{name}` endpoints look like 'tcp/127.0.0.1:7447'. Got {endpoint!r}."
                    )
        first, longest = self.connect_retry_ms
        if not 0 < first <= longest:
            raise ValueError(
                f"`connect_retry_ms` must be (first, longest) with 0 < first <= longest. "
                f"Got {self.connect_retry_ms!r}."
            )
        if self.config_file is not None and not os.path.isfile(self.config_file):
            raise ValueError(f"`config_file` does not exist: {self.config_file!r}.")

    @classmethod
    def from_strings(
        cls,
        mode: str = "peer",
        connect: str | None = None,
        listen: str | None = None,
        config_file: str | None = None,
        multicast_scouting: bool = False,
    ) -> ZenohConfig:
        """Build from CLI/env strings; endpoints are comma-separated."""

        def split(value: str | None) -> tuple[str, ...]:
            return tuple(e.strip() for e in (value or "").split(",") if e.strip())

        return cls(
            mode=mode,
            connect=split(connect),
            listen=split(listen),
            config_file=config_file or None,
            multicast_scouting=multicast_scouting,
        )

    def to_zenoh(self) -> Any:
        """The `zenoh.Config` this describes."""
        import zenoh

        conf = zenoh.Config.from_file(self.config_file) if self.config_file else zenoh.Config()
        conf.insert_json5("mode", json.dumps(self.mode))
        if self.connect:
            conf.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
            if not self.config_file:
                first, longest = self.connect_retry_ms
                retry = {"period_init_ms": first, "period_max_ms": longest}
                conf.insert_json5("connect/retry", json.dumps(retry))
        if self.listen:
            conf.insert_json5("listen/endpoints", json.dumps(list(self.listen)))
        elif self.mode == "peer" and not self.config_file:
            # Left alone, a zenoh peer listens on every interface (tcp/[::]:0), so anyone who
            # can reach the machine joins the network. A peer that was given nowhere to listen
            # listens on loopback only; say `listen` to be reachable from elsewhere.
            conf.insert_json5("listen/endpoints", json.dumps([LOOPBACK_LISTEN]))
        conf.insert_json5("scouting/multicast/enabled", json.dumps(self.multicast_scouting))
        for key, value in self.overrides.items():
            conf.insert_json5(key, json.dumps(value))
        return conf


class ZenohSettings(Settings):
    """The `--zenoh-*` settings shared by `serve`, `robot` and `record`."""

    zenoh_mode: Literal["peer", "client", "router"] = Field(
        "peer", description="zenoh session mode"
    )
    zenoh_connect: str = Field(
        "", description="comma-separated endpoints to connect to, e.g. tcp/127.0.0.1:7447"
    )
    zenoh_listen: str = Field(
        "",
        description="comma-separated endpoints to listen on; a peer without any listens on "
        "loopback only",
    )
    zenoh_config: str | None = Field(
        None, description="zenoh JSON5 config file for TLS, user/password, access control"
    )
    zenoh_prefix: str = Field(DEFAULT_PREFIX, description="key-expression prefix of every channel")

    @model_validator(mode="after")
    def _valid_zenoh(self) -> ZenohSettings:
        self.zenoh()  # a bad endpoint or a missing config file fails here, naming it
        self.keys()
        return self

    def zenoh(self) -> ZenohConfig:
        return ZenohConfig.from_strings(
            mode=self.zenoh_mode,
            connect=self.zenoh_connect,
            listen=self.zenoh_listen,
            config_file=self.zenoh_config,
        )

    def keys(self) -> KeySpace:
        return KeySpace(self.zenoh_prefix)


@contextmanager
def open_session(config: ZenohConfig) -> Iterator[Any]:
    """A zenoh session for the duration of the `with` block, closed on exit."""
    import zenoh

    session = zenoh.open(config.to_zenoh())
    try:
        yield session
    finally:
        session.close()
