"""Where does a DDPM decide between two gaits? Its x0 estimate at each noise level of a start window.

    .venv/bin/python scripts/denoiser_probe.py runs/go1_walk --resets 2 --repeats 20

For held-out start windows (the padded stand, as in `diffuseloco diagnose modes`), noise each
expert's own next actions to level t (x_t = sqrt(ᾱ_t) x0 + sqrt(1 - ᾱ_t) ε) and ask the trained
network for its clean estimate x̂0 (converted from ε for ε-prediction). Prints λ of x̂0 on the
segment trot (0) → pace (1): a denoiser that has learned two modes returns λ near 0 from a noised
trot plan and near 1 from a noised pace plan once the noise is small enough, and 0.5 (the balanced
data's mean) at the highest levels; one that returns the same λ for both has not learned them.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from protocol import go1
from sim.env import Go1Env
from sim.evaluation.modes import ModeCensusConfig, build_windows, segment_projection
from trainer.rundir import load_run


def probe(run_dir: str, resets: int, repeats: int, goal: tuple[float, float, float]) -> None:
    torch.set_num_threads(1)
    policy = load_run(run_dir).policy
    net, sched, norm = policy.network, policy.schedule, policy.normalizer.action
    cfg = ModeCensusConfig(goals=(goal,), resets=resets, mid_ticks=(60,))
    windows = [w for w in build_windows(Go1Env(), cfg, net.cfg.history, net.cfg.horizon)]
    gen = torch.Generator().manual_seed(0)
    for w in (w for w in windows if w.kind == "start"):
        states, actions, goals = (torch.as_tensor(x, dtype=torch.float32)[None] for x in w.history)
        io, g = policy._condition(states, actions, goals)
        kv = net.encode_condition(io, g)
        refs = {
            e: norm.normalize(torch.as_tensor(w.references[e], dtype=torch.float32))
            for e in ("trot", "pace")
        }
        print(f"reset {w.reset}: |trot - pace| = {float((refs['trot'] - refs['pace']).norm()):.2f}")
        for t in range(sched.num_train_timesteps - 1, -1, -1):
            ab = float(sched.alphas_cumprod[t])
            cells = []
            for name, x0 in refs.items():
                lam = []
                for _ in range(repeats):
                    xt = ab**0.5 * x0 + (1 - ab) ** 0.5 * torch.randn(x0.shape, generator=gen)
                    with torch.no_grad():
                        out = net.denoise(xt[None], net.time_token(torch.tensor([t])), kv)[0]
                    est = (
                        out
                        if policy.config.prediction == "sample"
                        else ((xt - (1 - ab) ** 0.5 * out) / ab**0.5)
                    )
                    lam.append(segment_projection(est[None].numpy(), refs["trot"], refs["pace"])[0])
                cells.append(f"from noised {name}: λ(x̂0) {np.mean(lam):.2f} ± {np.std(lam):.2f}")
            print(f"  t={t} ᾱ={ab:.3f}  " + "   ".join(cells))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a training run (holds last.pt)")
    parser.add_argument("--resets", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument(
        "--goal", default=f"0.5,0,{go1.HOME_TRUNK_HEIGHT}", help="vx,yaw_rate,height"
    )
    args = parser.parse_args(argv)
    goal = tuple(float(x) for x in args.goal.split(","))
    probe(args.run_dir, args.resets, args.repeats, goal)


if __name__ == "__main__":
    main()
