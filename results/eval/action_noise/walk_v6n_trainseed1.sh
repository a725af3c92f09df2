#!/usr/bin/env bash
# The shipped go1_walk's recipe, data and lineage (3 M, then resumed to 6 M) with training seed 1:
# the second training seed behind "action noise made the default stable".
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/action_noise
run=runs/go1_walk_v6n_s1
[ -d data/go1_walk_v6n.zarr ] || .venv/bin/diffuseloco collect --out data/go1_walk_v6n.zarr --experts trot,pace \
    --episode-time 5,15 --transitions 1000000 --workers 2 --seed 0 --action-noise 0.5
recipe="--config small --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 60 --num-threads 1 --seed 1 --no-progress"
.venv/bin/diffuseloco train --data data/go1_walk_v6n.zarr --out $run --samples 3000000 $recipe
.venv/bin/diffuseloco train --data data/go1_walk_v6n.zarr --out $run --samples 6000000 $recipe  # resumes at 3 M
.venv/bin/diffuseloco export $run --out $run/walk_v6n_6m_s1.onnx
ck=checkpoint:$run/walk_v6n_6m_s1.onnx
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s \
      --json $r/walk_v6n_6m_trainseed1_seed$s.json > $r/walk_v6n_6m_trainseed1_seed$s.md
done
.venv/bin/diffuseloco eval --policy $ck --suite paper --trials 4 --seed 0 \
    --model sim/assets/go1_variant_damped_soft.xml \
    --json $r/walk_v6n_6m_trainseed1_variant.json > $r/walk_v6n_6m_trainseed1_variant.md
.venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed 0 --push \
    --json $r/walk_v6n_6m_trainseed1_push_seed0.json > $r/walk_v6n_6m_trainseed1_push_seed0.md
