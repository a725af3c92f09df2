"""A served checkpoint as a lockstep `SequencePolicy`: each call is one inference query over Zenoh.

`diffuseloco eval --policy checkpoint:PATH --via zenoh` runs sim's evaluation harness with this
policy against a real `diffuseloco serve` process, so the served path and the in-process path
(`server.engine_policy.EnginePolicy`) are measured by the same harness. Each trial's requests carry
the robot id `eval-<trial seed>` and count from 1, as the in-process policy's noise stream does
(`protocol.keys.trial_robot_id`), so both see the same sampling noise.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from protocol.errors import ErrorCode
from protocol.keys import KeySpace, trial_robot_id
from protocol.messages import InferenceRequest
from robot_client.inference_client import InferenceClient, Outcome


class RemotePolicyError(RuntimeError):
    """The server answered with an error, or not at all, within the timeout."""


class RemotePolicy:
    """Blocking inference queries to whichever server replica answers (QueryTarget.BEST_MATCHING)."""

    def __init__(
        self,
        session: Any,
        keys: KeySpace,
        history: int,
        horizon: int,
        robot_id: str = "eval",
        timeout: float = 10.0,
    ) -> None:
        self.history = history
        self.horizon = horizon
        self._session, self._keys = session, keys
        self._client = InferenceClient(session, keys, robot_id)
        self._base_id = robot_id
        self._robot_id = robot_id
        self._timeout = timeout
        self._seq = 0
        self.checkpoint_ids: set[str] = set()
        self.round_trip_ms: list[float] = []

    def reset(self, seed: int | None = None) -> None:
        """A trial's start: with `seed`, requests under the trial's own robot id from seq 1 (the
        server's noise for them follows from the seed); without, seq keeps counting."""
        if seed is not None:
            self._robot_id = trial_robot_id(self._base_id, seed)
            self._client = InferenceClient(self._session, self._keys, self._robot_id)
            self._seq = 0

    def wait_until_served(self, timeout: float) -> None:
        """Block until a server answers (routes appear a moment after connecting)."""
        if not self._client.wait_until_reachable(timeout):
            raise RemotePolicyError(f"no inference server reachable on {self._client.key}")

    def __call__(
        self, states: np.ndarray, prev_actions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        self._seq += 1
        now = time.time()
        request = InferenceRequest(
            robot_id=self._robot_id,
            seq=self._seq,
            tick=self._seq,
            sent_at=now,
            deadline=now + self._timeout,  # lockstep: the simulator waits
            states=states,
            actions=prev_actions,
            goals=goals,
        )
        start = time.perf_counter()
        for result in self._client.query(request, self._timeout):
            if result.outcome is Outcome.OK:
                if result.reply.seq != self._seq:  # type: ignore[union-attr]
                    continue  # not ours: never apply another request's plan
                self.round_trip_ms.append((time.perf_counter() - start) * 1e3)
                self.checkpoint_ids.add(result.reply.checkpoint_id)  # type: ignore[union-attr]
                return result.actions
            raise RemotePolicyError(result.describe())
        raise RemotePolicyError(
            f"no reply to seq {self._seq} within {self._timeout} s ({ErrorCode.DEADLINE_EXPIRED})"
        )


@contextmanager
def served_checkpoint(path: str, ready_timeout: float = 120.0) -> Iterator[RemotePolicy]:
    """Start `diffuseloco serve` on `path` (loopback, insecure-local, its own temp checkpoint dir),
    yield a `RemotePolicy` connected to it over Zenoh, and stop the server on exit."""
    import secrets
    import tempfile
    from pathlib import Path

    from protocol.session import ZenohConfig, open_session
    from server.process import ServerProcess

    with tempfile.TemporaryDirectory(prefix="diffuseloco-eval-") as ckpt_dir:
        server = ServerProcess.loopback(Path(path), ckpt_dir, secrets.token_urlsafe(24))
        try:
            server.start(ready_timeout=ready_timeout)
            meta = server.status["active_checkpoint"]["metadata"]
            with open_session(ZenohConfig(mode="peer", connect=(server.zenoh_listen,))) as session:
                policy = RemotePolicy(
                    session, KeySpace(), history=int(meta["history"]), horizon=int(meta["horizon"])
                )
                policy.wait_until_served(timeout=30.0)
                yield policy
        finally:
            server.stop()
