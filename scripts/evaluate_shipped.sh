#!/usr/bin/env bash
# Export the shipped checkpoints from their training runs and evaluate them on the `paper` suite
# (the README's tables). Run after the `diffuseloco train` commands in the README.
#   checkpoints/go1_walk.onnx         runs/go1_walk         small, DDPM 10 steps (the default the demo serves)
#   checkpoints/go1_walk_int8.onnx    runs/go1_walk         the same weights, 8-bit per-step matrices
#   checkpoints/go1_walk_ddim5.onnx   runs/go1_walk         the same weights, DDIM 5 steps
#   checkpoints/go1_walk_tf_rhc.onnx  runs/go1_walk_tf_rhc  small/tf-rhc, the MSE baseline
set -euo pipefail
cd "$(dirname "$0")/.."
dl=.venv/bin/diffuseloco
$dl export runs/go1_walk --out checkpoints/go1_walk.onnx
$dl export runs/go1_walk --weights int8 --out checkpoints/go1_walk_int8.onnx
$dl export runs/go1_walk --sampler ddim --steps 5 --out checkpoints/go1_walk_ddim5.onnx
$dl export runs/go1_walk_tf_rhc --out checkpoints/go1_walk_tf_rhc.onnx
cp runs/go1_walk/loss_curve.png checkpoints/go1_walk_loss_curve.png
cp runs/go1_walk_tf_rhc/loss_curve.png checkpoints/go1_walk_tf_rhc_loss_curve.png
mkdir -p results/eval
for name in go1_walk go1_walk_int8 go1_walk_ddim5 go1_walk_tf_rhc; do
  $dl eval --policy checkpoint:checkpoints/$name.onnx --suite paper --trials 5 --seed 0 \
    --json results/eval/$name.json | tee results/eval/$name.md
done
$dl eval --policy checkpoint:checkpoints/go1_walk.onnx --suite paper --trials 5 --seed 0 --via zenoh \
  --json results/eval/go1_walk_via_zenoh.json | tee results/eval/go1_walk_via_zenoh.md
