"""Zenoh key expressions: the one place where channel names are spelled.

All channels live under one configurable prefix (default `diffuseloco`), so several deployments can
share a Zenoh network. Ids are validated so that a robot id can never inject key-expression syntax.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from protocol.errors import ErrorCode, ProtocolError

DEFAULT_PREFIX = "diffuseloco"
# Letters, digits, '-', '_' and '.', 1-64 chars: no '/', '*', '$', '?', '#' (key-expression syntax).
ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")
_PREFIX_PATTERN = re.compile(r"^[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*$")


def validate_id(value: object, what: str = "robot_id") -> str:
    """Return `value` if it is a valid robot/server id, else raise ProtocolError(BAD_ROBOT_ID)."""
    if not isinstance(value, str) or not ID_PATTERN.fullmatch(value):
        raise ProtocolError(
            ErrorCode.BAD_ROBOT_ID,
            f"`{what}` must match {ID_PATTERN.pattern}. Got {value!r:.80}.",
        )
    return value


def trial_robot_id(base_id: str, trial_seed: int) -> str:
    """The robot id of one evaluation trial's requests (`eval-1003`): the server draws a request's
    sampling noise from (its seed, robot id, seq), so a trial sent under its own id from seq 1 gets
    noise that follows from its seed alone, in process and over the wire alike."""
    return validate_id(f"{base_id}-{int(trial_seed)}")


@dataclass(frozen=True)
class KeySpace:
    """Builders for every key expression under one prefix."""

    prefix: str = DEFAULT_PREFIX

    def __post_init__(self) -> None:
        if not _PREFIX_PATTERN.fullmatch(self.prefix):
            raise ValueError(f"`prefix` must be slash-separated plain chunks. Got {self.prefix!r}.")

    # Inference: queryable on the server (wildcard), `get` from each robot.
    def infer(self, robot_id: str) -> str:
        return f"{self.prefix}/policy/infer/{validate_id(robot_id)}"

    def infer_all(self) -> str:
        return f"{self.prefix}/policy/infer/*"

    # Server -> robot, on request: the active checkpoint's id and metadata (its goal ranges).
    def checkpoint_info(self) -> str:
        return f"{self.prefix}/policy/checkpoint"

    # Control surface -> robot.
    def goal(self, robot_id: str) -> str:
        return f"{self.prefix}/robot/{validate_id(robot_id)}/goal"

    # Robot -> anyone: proprioception, applied action, goal, tick (what a recorder stores).
    def state(self, robot_id: str) -> str:
        return f"{self.prefix}/robot/{validate_id(robot_id)}/state"

    def state_all(self) -> str:
        return f"{self.prefix}/robot/*/state"

    # Robot -> anyone: true base velocity, contacts, mode, latency.
    def telemetry(self, robot_id: str) -> str:
        return f"{self.prefix}/robot/{validate_id(robot_id)}/telemetry"

    def telemetry_all(self) -> str:
        return f"{self.prefix}/robot/*/telemetry"

    # Liveliness tokens.
    def server_alive(self, server_id: str) -> str:
        return f"{self.prefix}/alive/server/{validate_id(server_id, 'server_id')}"

    def servers_alive(self) -> str:
        return f"{self.prefix}/alive/server/*"

    def robot_alive(self, robot_id: str) -> str:
        return f"{self.prefix}/alive/robot/{validate_id(robot_id)}"

    def robots_alive(self) -> str:
        return f"{self.prefix}/alive/robot/*"

    def robot_id_from(self, key: str) -> str:
        """The robot id inside a concrete robot-channel or infer key; ProtocolError if none."""
        parts = str(key).split("/")
        plen = len(self.prefix.split("/"))
        rest = parts[plen:]
        if len(rest) >= 2 and rest[0] == "robot":
            return validate_id(rest[1])
        if len(rest) == 3 and rest[:2] == ["policy", "infer"]:
            return validate_id(rest[2])
        if len(rest) == 3 and rest[:2] == ["alive", "robot"]:
            return validate_id(rest[2])
        raise ProtocolError(ErrorCode.BAD_ROBOT_ID, f"no robot id in key {key!r:.120}")
