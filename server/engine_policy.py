"""An ONNX checkpoint as an in-process receding-horizon policy, for evaluation and benchmarks.

    policy = EnginePolicy.from_path("checkpoints/go1_walk.onnx", seed=0)
    plan = policy(states, prev_actions, goals)  # (h,30), (h,12), (h,3) -> (n,12)

It satisfies sim's `SequencePolicy` protocol structurally (no import of sim), and draws noise
exactly as the served path does (`NoiseSource(seed).draw(robot_id, seq, ...)`, seq counting calls
from 1 like a robot's request numbers), so an in-process and a served lockstep run of the same
checkpoint see the same noise. `reset(trial_seed)` starts a trial on its own stream, robot id
`eval-<trial_seed>` from seq 1 (`protocol.keys.trial_robot_id`), so each trial's noise follows from its seed;
`reset()` keeps one stream counting across trials.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from protocol.keys import trial_robot_id
from server.engine import EngineConfig, InferenceEngine, NoiseSource


class EnginePolicy:
    """A checkpoint behind the `SequencePolicy` interface: history, horizon, __call__, reset."""

    def __init__(self, engine: InferenceEngine, seed: int = 0, robot_id: str = "eval") -> None:
        self.engine = engine
        self.history = engine.history
        self.horizon = engine.horizon
        self.checkpoint_id = engine.checkpoint_id
        self.goal_ranges = engine.goal_ranges  # name -> (lo, hi) the checkpoint was trained on
        self._noise = NoiseSource(seed)
        self._base_id = robot_id
        self._robot_id = robot_id
        # Calls so far: call k draws the noise of seq k. Setting it replays a run from that call.
        self.seq = 0

    @classmethod
    def from_path(
        cls, path: str | Path, seed: int = 0, config: EngineConfig | None = None
    ) -> EnginePolicy:
        return cls(InferenceEngine.from_path(path, config or EngineConfig()), seed=seed)

    @property
    def default_goal(self) -> np.ndarray:
        return np.asarray(self.engine.default_goal, dtype=np.float32)

    def reset(self, seed: int | None = None) -> None:
        """A trial's start: with `seed`, its own noise stream from seq 1; without, seq keeps
        counting (the history lives with the caller either way)."""
        if seed is not None:
            self._robot_id = trial_robot_id(self._base_id, seed)
            self.seq = 0

    def __call__(
        self, states: np.ndarray, prev_actions: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        self.seq += 1
        noise = self._noise.draw(self._robot_id, self.seq, self.engine.noise_shape)
        return self.engine.infer_one(states, prev_actions, goals, noise)


def resolve_checkpoint(path: str) -> EnginePolicy:
    """`checkpoint:PATH` for `diffuseloco eval` (registered by `diffuseloco_cli.wiring`)."""
    return EnginePolicy.from_path(path)
