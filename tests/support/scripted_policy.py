"""A scripted stand-in for the policy server: a real Zenoh queryable with deterministic plans.

Row i of the plan for request tick t0 is the stand pose with two joints offset by codes of the tick
it is meant for (t0 + i) and of t0, so a test can read back from any applied action which plan and
which tick it came from. Faults (drop, delay, duplicate, error reply, wrong tick) are scripted per
request tick.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from protocol.codec import decode, encode
from protocol.errors import ErrorCode
from protocol.keys import KeySpace
from protocol.messages import CheckpointInfo, ErrorReply, InferenceReply, InferenceRequest
from protocol.session import ZenohConfig
from protocol.spaces import DEFAULT_HISTORY
from sim.env import STAND_ACTION

CODE_STEP = 1e-3  # rad per code unit
GOAL_RANGES = {"vx": [-1.0, 1.0], "yaw_rate": [-1.0, 1.0], "height": [0.2, 0.32]}
CODE_MOD = 50
TARGET_JOINT = 0  # FR hip carries (t0 + i) % CODE_MOD
START_JOINT = 3  # FL hip carries t0 % CODE_MOD


def scripted_plan(start_tick: int, horizon: int) -> np.ndarray:
    """(n, 12) plan whose row i encodes the tick it is for and the plan's start tick."""
    plan = np.tile(np.asarray(STAND_ACTION, dtype=np.float32), (horizon, 1))
    for i in range(horizon):
        plan[i, TARGET_JOINT] += CODE_STEP * ((start_tick + i) % CODE_MOD)
        plan[i, START_JOINT] += CODE_STEP * (start_tick % CODE_MOD)
    return plan


def decode_codes(action: np.ndarray) -> tuple[int, int]:
    """(target tick, start tick) modulo CODE_MOD read back from an action of `scripted_plan`."""
    stand = np.asarray(STAND_ACTION, dtype=np.float64)
    target = round((float(action[TARGET_JOINT]) - stand[TARGET_JOINT]) / CODE_STEP)
    start = round((float(action[START_JOINT]) - stand[START_JOINT]) / CODE_STEP)
    return target, start


# A fault script maps a request to one of: "reply", "drop", "duplicate", "error", "wrong_tick",
# or a float (reply after that many seconds).
Script = Callable[[InferenceRequest], object]


class ScriptedPolicy:
    """The test double of the server's queryable on `keys.infer("*")`."""

    def __init__(
        self,
        config: ZenohConfig,
        prefix: str = "diffuseloco",
        horizon: int = 4,
        script: Script | None = None,
    ) -> None:
        import zenoh

        self.horizon = horizon
        self.script: Script = script or (lambda _req: "reply")
        self.requests: list[InferenceRequest] = []
        self.actions_sent: dict[int, str] = {}  # request tick -> what the script did
        self._lock = threading.Lock()
        self._timers: list[threading.Timer] = []
        self.session = zenoh.open(config.to_zenoh())
        keys = KeySpace(prefix)
        self.goal_ranges = dict(GOAL_RANGES)
        self.history: object = DEFAULT_HISTORY  # the h its checkpoint info names
        self.info_queries = 0  # checkpoint-info queries answered
        # What a real server also does: hold a server liveliness token (robots trust only such
        # ids) and answer the checkpoint query (robots check goals against its ranges).
        self._token = self.session.liveliness().declare_token(keys.server_alive("scripted"))
        self._info = self.session.declare_queryable(keys.checkpoint_info(), self._on_info)
        self._queryable = self.session.declare_queryable(keys.infer_all(), self._on_query)

    def _on_info(self, query) -> None:
        with self._lock:
            self.info_queries += 1
        metadata = {"goal_ranges": self.goal_ranges, "history": self.history}
        info = CheckpointInfo("scripted.onnx", "scripted", 0, metadata, active=True)
        query.reply(query.key_expr, encode(info))

    def _reply(self, query, req: InferenceRequest, tick: int | None = None) -> None:
        tick = req.tick if tick is None else tick
        reply = InferenceReply(
            robot_id=req.robot_id,
            seq=req.seq,
            tick=tick,
            actions=scripted_plan(tick, self.horizon),
            checkpoint_id="scripted",
            server_id="scripted",
            queue_ms=0.0,
            infer_ms=0.0,
            batch_size=1,
        )
        query.reply(query.key_expr, encode(reply))

    def _on_query(self, query) -> None:
        req = decode(query.payload.to_bytes(), expect=InferenceRequest)
        action = self.script(req)
        with self._lock:
            self.requests.append(req)
            self.actions_sent[req.tick] = str(action)
        if action == "drop":
            return
        if action in ("error", "model_mismatch"):
            code = ErrorCode.OVERLOADED if action == "error" else ErrorCode.MODEL_MISMATCH
            err = ErrorReply(code=code.value, message="scripted", server_id="scripted")
            query.reply_err(encode(err))
        elif action == "duplicate":
            self._reply(query, req)
            self._reply(query, req)
        elif action == "wrong_tick":
            self._reply(query, req, tick=req.tick + 1)
        elif isinstance(action, float):
            # Zenoh delivers a reply only once the Query object is dropped (query finalization),
            # so the timer must not keep the query alive after replying.
            holder = [query]

            def late() -> None:
                self._reply(holder.pop(), req)

            timer = threading.Timer(action, late)
            timer.daemon = True
            self._timers.append(timer)
            timer.start()
        else:
            self._reply(query, req)

    def close(self) -> None:
        for timer in self._timers:
            timer.cancel()
        for entity in (self._queryable, self._info, self._token):
            entity.undeclare()
        self.session.close()
