"""A real-time simulated robot in a thread, instrumented to prove what it applied.

`InstrumentedRobot` wraps the robot's own transport: every request it sends is recorded with its
seq, tick and episode, and every answer the transport hands to the loop is counted per seq. After
the run, `audit()` checks each tick record against that ledger: the plan a tick used was made for
that plan's start tick in the same episode, its row is `tick - plan_tick` within the horizon, and
no request got two inference replies.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from protocol.messages import RobotMode
from protocol.session import ZenohConfig
from robot_client.config import RobotClientConfig
from robot_client.loop import RobotClient
from robot_client.records import RunSummary


def assert_back_on_the_policy(modes: list[str]) -> None:
    """A recovered robot: its last 20 ticks have no SAFE and at most two ticks off the policy
    (one late reply on a loaded 2-core machine falls back to the plan buffer, by design)."""
    tail = modes[-20:]
    assert RobotMode.SAFE.value not in tail, tail
    assert sum(mode != RobotMode.POLICY.value for mode in tail) <= 2, tail


@dataclass
class Audit:
    """What a fault did to the robot (all counts in ticks unless named otherwise)."""

    ticks: int
    mode_ticks: dict[str, int]
    longest_fallback: int  # consecutive non-POLICY ticks after start-up
    wrong_tick: int  # records whose plan was not made for the tick it was applied to
    answered_twice: int  # request seqs with more than one inference reply
    unanswered: int  # requests that ended with no server answer (timed out in an outage)
    falls: int
    errors: dict[str, int]
    dropped: dict[str, int]
    checkpoint_ids: list[str]
    problems: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["problems"] = self.problems[:5]
        return out


class InstrumentedRobot:
    """Run `RobotClient` in real time on a thread; `records` grows while it runs."""

    def __init__(self, zenoh: ZenohConfig, robot_id: str = "go1", **overrides: Any) -> None:
        values: dict[str, Any] = {
            "robot_id": robot_id,
            "zenoh": zenoh,
            "lockstep": False,
            "history": 8,
            "startup_wait": 30.0,
            "reset_on_fall": True,
            "stand_after": 0.0,  # follow the plans under the stop goal, not the robot's stand hold
        }
        values.update(overrides)
        self.client = RobotClient(RobotClientConfig(**values))
        self.sent: dict[int, tuple[int, int]] = {}  # seq -> (tick, episode)
        self.answers: Counter[int] = Counter()  # seq -> inference replies received
        self.server_answers: Counter[int] = Counter()  # seq -> replies or error replies
        self.finished: set[int] = set()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.summary: RunSummary | None = None
        transport = self.client.transport
        request, put, finish = transport.request, transport.inbox.put, transport.inbox.finish

        def recorded_request(req: Any, timeout: float) -> bool:
            self.sent[req.seq] = (req.tick, self.client.episode)
            return request(req, timeout)

        def counted_put(item: Any) -> None:
            if item.reply is not None:
                self.answers[item.request_seq] += 1
            if item.reply is not None or item.error is not None:
                self.server_answers[item.request_seq] += 1
            put(item)

        def counted_finish(seq: int) -> None:
            self.finished.add(seq)
            finish(seq)

        transport.request = recorded_request  # type: ignore[method-assign]
        transport.inbox.put = counted_put  # type: ignore[method-assign]
        transport.inbox.finish = counted_finish  # type: ignore[method-assign]

    # Running ------------------------------------------------------------------------------------

    def start(self) -> InstrumentedRobot:
        def run() -> None:
            self.summary = self.client.run(stop=self._stop)

        self._thread = threading.Thread(target=run, name="robot", daemon=True)
        self._thread.start()
        return self

    @property
    def records(self) -> list[Any]:
        summary = self.client._summary
        return [] if summary is None else summary.records

    def wait_policy_ticks(self, n: int, after: int = 0, timeout: float = 60.0) -> None:
        """Block until `n` POLICY ticks were recorded after record index `after`."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if sum(r.mode == "policy" for r in self.records[after:]) >= n:
                return
            time.sleep(0.05)
        modes = Counter(r.mode for r in self.records[after:])
        raise TimeoutError(f"only {modes} after tick {after}")

    def stop(self) -> RunSummary:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(30.0)
        self.client.close()
        assert self.summary is not None
        return self.summary

    # Checking -----------------------------------------------------------------------------------

    def audit(self, horizon: int = 4) -> Audit:
        summary = self.summary
        assert summary is not None, "stop() first"
        problems: list[str] = []
        wrong = 0
        longest = run = 0
        for rec in summary.records:
            if rec.mode != "policy" and rec.tick > 0:
                run += 1
                longest = max(longest, run)
            else:
                run = 0
            if rec.plan_seq < 0:
                continue
            made_for = self.sent.get(rec.plan_seq)
            ok = (
                made_for is not None
                and made_for == (rec.plan_tick, rec.episode)
                and rec.plan_index == rec.tick - rec.plan_tick
                and 0 <= rec.plan_index < horizon
                and (rec.plan_index == 0) == (rec.mode == "policy")
            )
            if not ok:
                wrong += 1
                problems.append(
                    f"tick {rec.tick} ep {rec.episode} used seq {rec.plan_seq} "
                    f"(sent for {made_for}) row {rec.plan_index} in {rec.mode}"
                )
        twice = sum(1 for n in self.answers.values() if n > 1)
        unanswered = sum(1 for s in self.finished if self.server_answers[s] == 0)
        return Audit(
            ticks=summary.ticks,
            mode_ticks=dict(summary.mode_ticks),
            longest_fallback=longest,
            wrong_tick=wrong,
            answered_twice=twice,
            unanswered=unanswered,
            falls=summary.falls,
            errors=dict(summary.errors),
            dropped=dict(summary.dropped),
            checkpoint_ids=list(summary.checkpoint_ids),
            problems=problems,
        )
