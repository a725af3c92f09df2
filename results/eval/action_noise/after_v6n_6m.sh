#!/usr/bin/env bash
# Record of the commands run for this comparison (runs/go1_walk_v6n was then renamed runs/go1_walk).
set -uo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/action_noise
.venv/bin/diffuseloco export runs/go1_walk_v6n --out runs/go1_walk_v6n/go1_walk_v6n_6m.onnx
ck=checkpoint:runs/go1_walk_v6n/go1_walk_v6n_6m.onnx
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s --json $r/walk_v6n_6m_seed$s.json > $r/walk_v6n_6m_seed$s.md
done
.venv/bin/diffuseloco eval --policy $ck --suite paper --trials 4 --seed 0 \
    --model sim/assets/go1_variant_damped_soft.xml --json $r/walk_v6n_6m_variant.json > $r/walk_v6n_6m_variant.md
.venv/bin/diffuseloco diagnose modes runs/go1_walk_v6n/go1_walk_v6n_6m.onnx --experts trot,pace --resets 6 --draws 30 \
    --json $r/walk_v6n_6m_census.json --plot $r/walk_v6n_6m_census.png > $r/walk_v6n_6m_census.txt
.venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed 0 --push --json $r/walk_v6n_6m_push_seed0.json > $r/walk_v6n_6m_push_seed0.md
