#!/usr/bin/env bash
# Table II rows at the previous default's budget and lineage (go1_walk_v5 data; 3 M, then resumed to 6 M), same recipe.
# usage: bash results/eval/table2/train.sh NAME CONFIG [extra train flags]
set -euo pipefail
cd "$(dirname "$0")/../../.."  # the repository root
name=$1 config=$2; shift 2
for samples in 3000000 6000000; do
  .venv/bin/diffuseloco train --data data/go1_walk_v5.zarr --config "$config" --out runs/table2/$name \
    --samples $samples --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 60 \
    --num-threads 1 --seed 0 --no-progress "$@"
done
