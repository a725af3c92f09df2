#!/usr/bin/env bash
# Export the shipped checkpoints from their training runs and evaluate them on the `paper` suite
# (the README's tables). Run after the two `diffuseloco train` commands in the README.
#   checkpoints/go1_walk.onnx            runs/go1_walk       small/tf-rhc (the default the demo serves)
#   checkpoints/go1_walk_ddpm.onnx       runs/go1_walk_ddpm  small, DDPM 10 steps
#   checkpoints/go1_walk_ddpm_ddim5.onnx runs/go1_walk_ddpm  the same weights, DDIM 5 steps
set -euo pipefail
cd "$(dirname "$0")/.."
dl=.venv/bin/diffuseloco
$dl export runs/go1_walk --out checkpoints/go1_walk.onnx
$dl export runs/go1_walk_ddpm --out checkpoints/go1_walk_ddpm.onnx
$dl export runs/go1_walk_ddpm --sampler ddim --steps 5 --out checkpoints/go1_walk_ddpm_ddim5.onnx
mkdir -p results/eval
for name in go1_walk go1_walk_ddpm go1_walk_ddpm_ddim5; do
  $dl eval --policy checkpoint:checkpoints/$name.onnx --suite paper --trials 5 --seed 0 \
    --json results/eval/$name.json | tee results/eval/$name.md
done
for name in go1_walk go1_walk_ddpm; do
  $dl eval --policy checkpoint:checkpoints/$name.onnx --suite paper --trials 5 --seed 0 --via zenoh \
    --json results/eval/${name}_via_zenoh.json | tee results/eval/${name}_via_zenoh.md
done
