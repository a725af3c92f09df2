"""A sequence policy run in the loop the way the robot runs it (docs/architecture.md §4).

    driver = RecedingHorizon(policy)
    action = driver.act(obs.state, prev_action, goal)  # every 50 Hz tick, prev_action None at k = 0

Each tick pushes the token (s_t, a_{t-1}, g_t) and asks for the next plan from that history; the
action applied now is the first action of the plan asked for at the previous tick (the delayed
input: a_t comes from the history ending at s_{t-1}). Tick 0 has no earlier request, so a_0 is
bootstrapped from the padded history by one extra call. Only the first action of a plan is used.
The evaluation's rollouts and the collection's handover starts both step policies through this.
"""

from __future__ import annotations

import numpy as np

from sim.history import ProprioHistory


class RecedingHorizon:
    """One trial's history and pending plan around a `SequencePolicy`."""

    def __init__(self, policy) -> None:
        self.policy = policy
        self.history = ProprioHistory(policy.history)
        self._pending: np.ndarray | None = None  # the plan asked for at the previous tick

    def act(
        self, state: np.ndarray, prev_action: np.ndarray | None, goal: np.ndarray
    ) -> np.ndarray:
        """The action to apply at this tick (float64, (12,))."""
        self.history.push(state, prev_action, goal)
        states, actions, goals = self.history.arrays()
        if self._pending is None:  # tick 0: bootstrap a_0 from the padded history
            self._pending = np.asarray(self.policy(states, actions, goals))
        action = np.asarray(self._pending[0], dtype=np.float64)
        self._pending = np.asarray(self.policy(states, actions, goals))  # a_{t+1} .. a_{t+n}
        return action
