"""Question 5 probe (walk_noise_window_rule.md): the sampler's noise held per trial or correlated
across ticks, on `eval --goal 0.7,0,0.27 --trials 40 --seed S`'s trials (same dynamics draws and
trial seeds). Not a product option: the lead stopped at its selection step.

    .venv/bin/python results/eval/history/noise_window/noise_window_probe.py \
        checkpoints/go1_walk.onnx ma25 3 results/eval/history/noise_window/walk_ma25_start_s3.json

MODE: `held` (one draw per trial, every tick reuses it) or `maW` (the noise of call k is the sum
of the i.i.d. draws of calls k-W+1..k over sqrt(W): marginally N(0, I), consecutive calls
correlate (W-1)/W).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from server.engine_policy import EnginePolicy
from sim.evaluation.cli import evaluate
from sim.evaluation.metrics import dominant_gait
from sim.evaluation.suites import SuiteGoal


class HeldNoisePolicy(EnginePolicy):
    """One noise draw per trial, reused by every tick of it."""

    def reset(self, seed: int | None = None) -> None:
        # One stream across trials (the trial seed ignored), as when the probe ran.
        self.seq += 1
        self._held = self._noise.draw(self._robot_id, self.seq, self.engine.noise_shape)

    def __call__(self, states, prev_actions, goals):
        return self.engine.infer_one(states, prev_actions, goals, self._held)


class MovingSumNoisePolicy(EnginePolicy):
    """Call k's noise: the normalized sum of the i.i.d. draws of calls k-W+1..k."""

    def __init__(self, *args, window: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.window = window

    def reset(self, seed: int | None = None) -> None:
        """One stream across trials (the trial seed ignored), as when the probe ran."""

    def __call__(self, states, prev_actions, goals):
        self.seq += 1
        w = self.window
        draws = [
            self._noise.draw(self._robot_id, self.seq + w - j, self.engine.noise_shape)
            for j in range(w)
        ]
        noise = (np.sum(draws, axis=0) / np.sqrt(w)).astype(np.float32)
        return self.engine.infer_one(states, prev_actions, goals, noise)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("mode", help="held or maW, e.g. ma25")
    parser.add_argument("seed", type=int)
    parser.add_argument("json")
    args = parser.parse_args()
    engine = EnginePolicy.from_path(args.checkpoint).engine
    if args.mode == "held":
        policy: EnginePolicy = HeldNoisePolicy(engine)
    elif args.mode.startswith("ma"):
        policy = MovingSumNoisePolicy(engine, window=int(args.mode[2:]))
    else:
        raise SystemExit(f"MODE must be held or maW. Got {args.mode!r}.")
    goals = (SuiteGoal("custom", (0.7, 0.0, 0.27)),)
    results = evaluate(policy, goals, 40, seed=args.seed)
    with open(args.json, "w") as f:
        json.dump(
            {"policy": args.checkpoint, "mode": args.mode, "seed": args.seed, "results": results}, f
        )
    for r in results:
        leads: dict[str, int] = {}
        for t in r["per_trial"]:
            lead = dominant_gait(t["gait_share"])
            leads[lead] = leads.get(lead, 0) + 1
        print(r["name"], "stability", r["stability_pct"], "E_v", round(r["ev_pct_mean"], 1), leads)


if __name__ == "__main__":
    main()
