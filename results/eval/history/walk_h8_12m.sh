#!/usr/bin/env bash
# The shipped go1_walk's run (runs/go1_walk: h = 8, go1_walk_v6n, 6 M samples, training seed 1) copied
# and resumed to 12 M samples, the lineage that made the four-gait policy stable at 8 M (the cosine
# LR restarts at half its peak), then evaluated on eval seeds 0-2. Run
# results/eval/action_noise/walk_v6n_trainseed1.sh first (its run is runs/go1_walk).
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
run=runs/walk_h8_12m_s1
[ -d $run ] || cp -r runs/go1_walk $run
recipe="--config small --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 60 --num-threads 1 --seed 1 --no-progress"
.venv/bin/diffuseloco train --data data/go1_walk_v6n.zarr --out $run --samples 12000000 $recipe  # resumes at 6 M
tag=walk_h8_12m_s1
.venv/bin/diffuseloco export $run --out $run/$tag.onnx
for s in 0 1 2; do
  .venv/bin/diffuseloco eval --policy checkpoint:$run/$tag.onnx --suite paper --trials 10 --seed $s \
      --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
done
