"""The I/O-token history a sequence policy conditions on (docs/architecture.md §4).

Token k pairs the state s_k with the action a_{k-1} applied before s_k was measured, plus the goal g_k.
At episode start the buffer is padded by repeating token 0 = (s_0, STAND_ACTION, g_0) (STAND_ACTION = the home pose); the trainer pads
its windows the same way and the robot client reuses this class.
"""

from __future__ import annotations

import numpy as np

from protocol.spaces import ACTION_DIM, GOAL_DIM, STATE_DIM
from sim import constants as consts


class ProprioHistory:
    """A ring buffer of the last `history` tokens (its capacity); `arrays()` returns them oldest first,
    `arrays(k)` only the newest k of them (the robot keeps MAX_HISTORY and sends the server's h)."""

    def __init__(self, history: int, stand_action: np.ndarray | None = None) -> None:
        if history < 1:
            raise ValueError(f"`history` must be >= 1. Got {history}.")
        self.history = history
        self.stand_action = np.asarray(
            consts.HOME_POSE if stand_action is None else stand_action, dtype=np.float32
        )
        self._states = np.zeros((history, STATE_DIM), dtype=np.float32)
        self._actions = np.zeros((history, ACTION_DIM), dtype=np.float32)
        self._goals = np.zeros((history, GOAL_DIM), dtype=np.float32)
        self._count = 0
        self._head = 0  # index of the next write

    def reset(self) -> None:
        self._count = 0
        self._head = 0

    def __len__(self) -> int:
        """Tokens pushed since the last reset (not capped at h)."""
        return self._count

    def push(self, state: np.ndarray, prev_action: np.ndarray | None, goal: np.ndarray) -> None:
        """Append token (s_k, a_{k-1}, g_k). `prev_action` None means STAND_ACTION (k = 0)."""
        state = np.asarray(state, dtype=np.float32).reshape(STATE_DIM)
        action = self.stand_action if prev_action is None else prev_action
        action = np.asarray(action, dtype=np.float32).reshape(ACTION_DIM)
        goal = np.asarray(goal, dtype=np.float32).reshape(GOAL_DIM)
        if self._count == 0:  # pad: every slot holds token 0
            self._states[:] = state
            self._actions[:] = action
            self._goals[:] = goal
            self._head = 0
        else:
            self._states[self._head] = state
            self._actions[self._head] = action
            self._goals[self._head] = goal
            self._head = (self._head + 1) % self.history
        self._count += 1

    def arrays(self, k: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(states (k, 30), prev_actions (k, 12), goals (k, 3)): the newest k tokens (all of them
        when k is None), oldest first, copies; before k tokens were pushed, token 0 pads the front."""
        if self._count == 0:
            raise RuntimeError("ProprioHistory.arrays() called before the first push().")
        k = self.history if k is None else k
        if not 1 <= k <= self.history:
            raise ValueError(f"`k` must be in 1..{self.history}. Got {k}.")
        # Every slot holds token 0 until it is overwritten, so the newest k slots are padded right.
        order = (np.arange(self.history - k, self.history) + self._head) % self.history
        # Indexing with an array already copies: no second copy on the control loop's path.
        return self._states[order], self._actions[order], self._goals[order]
