#!/usr/bin/env bash
# Export the shipped checkpoints from their runs and evaluate them on the `paper` suite (README
# tables). Usage: bash scripts/evaluate_shipped.sh   (after the two `diffuseloco train` runs)
set -euo pipefail
cd "$(dirname "$0")/.."
dl=.venv/bin/diffuseloco
$dl export runs/go1_walk --out checkpoints/go1_walk.onnx
$dl export runs/go1_walk --sampler ddim --steps 5 --out checkpoints/go1_walk_ddim5.onnx
$dl export runs/go1_walk_tf-rhc --out checkpoints/go1_walk_tf-rhc.onnx
mkdir -p results/eval
for name in go1_walk go1_walk_ddim5 go1_walk_tf-rhc; do
  $dl eval --policy checkpoint:checkpoints/$name.onnx --suite paper --trials 5 --seed 0 \
    --json results/eval/$name.json | tee results/eval/$name.md
done
$dl eval --policy checkpoint:checkpoints/go1_walk.onnx --suite paper --trials 5 --seed 0 --via zenoh \
  --json results/eval/go1_walk_via_zenoh.json | tee results/eval/go1_walk_via_zenoh.md
