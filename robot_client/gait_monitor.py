"""The gait the robot is walking now, from its last second of foot contacts (for telemetry)."""

from __future__ import annotations

from collections import deque

import numpy as np

from sim.evaluation.metrics import classify_gait

WINDOW_TICKS = 50  # 1 s at 50 Hz: the window the transitions suite classifies gaits over
EVERY_TICKS = 25  # twice a second: a classification costs ~1 ms of numpy on the control thread, a gait lasts seconds


class GaitMonitor:
    """Feed one contact sample (FR, FL, RR, RL) per tick; `gait` is "" until a window is full."""

    def __init__(self, window_ticks: int = WINDOW_TICKS, every_ticks: int = EVERY_TICKS) -> None:
        if window_ticks < 10:
            raise ValueError(f"`window_ticks` must be >= 10. Got {window_ticks}.")
        if every_ticks < 1:
            raise ValueError(f"`every_ticks` must be >= 1. Got {every_ticks}.")
        self._window: deque[tuple[bool, ...]] = deque(maxlen=window_ticks)
        self._every = every_ticks
        self._since = 0
        self.gait = ""

    def reset(self) -> None:
        self._window.clear()
        self._since = 0
        self.gait = ""

    def push(self, contacts) -> str:
        self._window.append(tuple(bool(c) for c in contacts))
        self._since += 1
        if len(self._window) == self._window.maxlen and self._since >= self._every:
            self._since = 0
            self.gait = classify_gait(np.array(self._window, dtype=bool))
        return self.gait
