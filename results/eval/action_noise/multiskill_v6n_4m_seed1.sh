#!/usr/bin/env bash
# The same as multiskill_v6n_4m.sh with training seed 1 (a second seed before calling it better).
set -uo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/action_noise
.venv/bin/diffuseloco train --data data/go1_skills_v6n.zarr --config small --out runs/go1_multiskill_v6n_s1 \
    --samples 4000000 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 60 \
    --num-threads 1 --seed 1 --no-progress
.venv/bin/diffuseloco export runs/go1_multiskill_v6n_s1 --out runs/go1_multiskill_v6n_s1/multiskill_v6n_4m_s1.onnx
ck=checkpoint:runs/go1_multiskill_v6n_s1/multiskill_v6n_4m_s1.onnx
.venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed 0 \
    --json $r/multiskill_v6n_4m_trainseed1_seed0.json > $r/multiskill_v6n_4m_trainseed1_seed0.md
