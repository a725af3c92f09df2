#!/usr/bin/env bash
# The shipped go1_walk's recipe, data and lineage (3 M, then resumed to 6 M) with a 16-token history
# instead of 8: the h = 16 fix of the four-gait policy, tried on the two-gait walking default.
# Comparison: results/eval/action_noise/walk_v6n_trainseed1.sh (h = 8, same data, budget and seed).
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
seed=${1:-1}
run=runs/walk_h16_s$seed
[ -d data/go1_walk_v6n.zarr ] || .venv/bin/diffuseloco collect --out data/go1_walk_v6n.zarr --experts trot,pace \
    --episode-time 5,15 --transitions 1000000 --workers ${WORKERS:-2} --seed 0 --action-noise 0.5
recipe="--config small --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 60 --num-threads 1 --seed $seed --no-progress"
.venv/bin/diffuseloco train --data data/go1_walk_v6n.zarr --out $run --samples 3000000 $recipe
.venv/bin/diffuseloco train --data data/go1_walk_v6n.zarr --out $run --samples 6000000 $recipe  # resumes at 3 M
tag=walk_h16_6m_s$seed
.venv/bin/diffuseloco export $run --out $run/$tag.onnx
for s in 0 1 2; do
  .venv/bin/diffuseloco eval --policy checkpoint:$run/$tag.onnx --suite paper --trials 10 --seed $s \
      --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
done
