#!/usr/bin/env bash
# The shipped go1_multiskill (h = 16, 4 M samples; multiskill_h16_4m.sh) resumed to 8 M samples, the
# walking default's lineage (train, then resume with twice the budget: the cosine LR restarts at half
# its peak). Run multiskill_h16_4m.sh SEED first; its run directory is resumed in place.
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
seed=${1:-0}
run=runs/multiskill_h16_s$seed
.venv/bin/diffuseloco train --data data/go1_skills_v6n.zarr --config small --out $run --history 16 \
    --samples 8000000 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 \
    --start-repeats 60 --num-threads 1 --seed $seed --no-progress
tag=multiskill_h16_8m_s$seed
.venv/bin/diffuseloco export $run --out $run/$tag.onnx
for s in 0 1 2; do
  .venv/bin/diffuseloco eval --policy checkpoint:$run/$tag.onnx --suite paper --trials 10 --seed $s \
      --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
done
