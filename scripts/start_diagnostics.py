"""Is a checkpoint stuck at the stand? Two closed-loop probes of the start from standstill.

    .venv/bin/python scripts/start_diagnostics.py checkpoints/go1_walk.onnx --json out.json
    git show 7c01918:checkpoints/go1_walk_ddpm.onnx > /tmp/ddpm_v1.onnx   # the first release's DDPM
    .venv/bin/python scripts/start_diagnostics.py /tmp/ddpm_v1.onnx

- `fixed-noise`: the `paper` suite's forward goals with one noise draw held for a whole trial
  (the sampler becomes a deterministic map of the history). A policy whose start is a fixed point
  at the stand stays there, or falls, in most trials.
- `expert-warmup`: an expert (`--expert`, default trot) drives the first `--warmup` ticks (the
  policy sees its own history being written by the expert), then the checkpoint takes over with
  per-request noise. If the checkpoint walks here but not from the stand, the failure is the
  start, not the gait; with `--expert pace`, whether it keeps a pace it is handed shows whether it
  learned that gait at all.

Prints, per probe and goal, the mean forward velocity of each trial over its last 5 s and the gait
its feet show there (`sim.evaluation.metrics.classify_gait`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from server.engine import NoiseSource
from server.engine_policy import EnginePolicy
from sim.env import EnvConfig, Go1Env
from sim.evaluation.metrics import classify_gait
from sim.evaluation.suites import SUITES, trial_dynamics
from sim.experts import EXPERTS
from sim.history import ProprioHistory

TICKS = 750  # 15 s at 50 Hz
TAIL = 250  # the last 5 s


def plan(policy: EnginePolicy, history: ProprioHistory, noise: np.ndarray | None) -> np.ndarray:
    """The next plan from the history: per-request noise, or the trial's one held draw."""
    states, actions, goals = history.arrays()
    if noise is None:
        return policy(states, actions, goals)
    return policy.engine.infer_one(states, actions, goals, noise)


def probe(
    env: Go1Env,
    policy: EnginePolicy,
    goal: np.ndarray,
    trial: int,
    warmup: int,
    fixed: bool,
    expert_name: str = "trot",
) -> dict:
    """One trial with the rollout's delayed timing; the expert acts for the first `warmup` ticks.

    Its own loop rather than `sim.evaluation.rollout`: the hand-over from expert to policy inside
    a trial is a probe's need, not an evaluation's."""
    obs = env.reset(seed=1000 + trial, dynamics=trial_dynamics(0, 0, trial))
    expert = EXPERTS[expert_name]()
    expert.reset(env.truth())
    history = ProprioHistory(policy.history)
    shape = policy.engine.noise_shape
    noise = NoiseSource(0).draw("fixed-noise", trial, shape) if fixed else None
    prev, pending, vx, contacts = None, None, [], []
    for tick in range(TICKS):
        history.push(obs.state, prev, goal)
        if tick < warmup:
            action = expert.act(env.truth(), goal)
        else:
            if pending is None:  # bootstrap a_0 from the padded history, as rollout does
                pending = plan(policy, history, noise)
            action = np.asarray(pending[0], dtype=np.float64)
        pending = plan(policy, history, noise)
        obs = env.step(action)
        prev = action
        vx.append(float(obs.base_lin_vel_body[0]))
        contacts.append(obs.foot_contacts)
        if obs.fallen:
            return {"fell": True, "mean_vx": None, "gait": None}
    gait = classify_gait(np.asarray(contacts[-TAIL:], dtype=bool))
    return {"fell": False, "mean_vx": float(np.mean(vx[-TAIL:])), "gait": gait}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--warmup", type=int, default=50, help="expert ticks before the policy")
    parser.add_argument("--expert", default="trot", choices=sorted(EXPERTS), help="warm-up gait")
    parser.add_argument("--json", default="")
    args = parser.parse_args(argv)
    env = Go1Env(EnvConfig())
    policy = EnginePolicy.from_path(args.checkpoint)
    goals = [g for g in SUITES["paper"] if g.name.startswith("forward")]
    probes = {"fixed-noise": (0, True), "expert-warmup": (args.warmup, False)}
    out: dict = {
        "checkpoint": args.checkpoint,
        "warmup_ticks": args.warmup,
        "warmup_expert": args.expert,
        "probes": {},
    }
    for name, (warmup, fixed) in probes.items():
        rows = {}
        for g in goals:
            goal = np.asarray(g.goal, dtype=np.float64)
            rows[g.name] = [
                probe(env, policy, goal, t, warmup, fixed, args.expert) for t in range(args.trials)
            ]
            cells = ", ".join(
                "fell" if r["fell"] else f"{r['mean_vx']:.2f} ({r['gait']})" for r in rows[g.name]
            )
            print(f"{name:14s} {g.name:12s} mean vx per trial (m/s): {cells}", flush=True)
        out["probes"][name] = rows
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
