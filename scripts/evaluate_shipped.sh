#!/usr/bin/env bash
# Export the shipped checkpoints from their training runs and evaluate them (the tables in docs/results.md).
# Run after the `diffuseloco train` commands in the README.
#   checkpoints/go1_walk.onnx         runs/go1_walk        small, h = 16, DDPM 10 steps, trot + pace (default)
#   checkpoints/go1_walk_int8.onnx    go1_walk.onnx        the same weights, 8-bit per-step matrices
#   checkpoints/go1_walk_ddim5.onnx   runs/go1_walk        the same run, DDIM 5 steps
#   checkpoints/go1_multiskill.onnx   runs/go1_multiskill  small, DDPM 10 steps, trot/pace/bound/pronk
# `go1_walk_tf_rhc.onnx` (the MSE baseline) is the previous release's file, not re-exported here.
#   bash scripts/evaluate_shipped.sh [export|paper|transitions|variant|zenoh|census|all]
# NAMES (default: both DDPMs) and SEEDS (paper suite, default 0 1 2) narrow a run.
set -euo pipefail
cd "$(dirname "$0")/.."
dl=.venv/bin/diffuseloco
what=${1:-all}
variant=sim/assets/go1_variant_damped_soft.xml
mkdir -p results/eval
names=" ${NAMES:-go1_walk go1_multiskill} "
if [[ $what == export || $what == all ]]; then
  if [[ $names == *" go1_walk "* ]]; then
    $dl export runs/go1_walk --out checkpoints/go1_walk.onnx
    $dl export checkpoints/go1_walk.onnx --weights int8 --out checkpoints/go1_walk_int8.onnx
    $dl export runs/go1_walk --sampler ddim --steps 5 --out checkpoints/go1_walk_ddim5.onnx
    cp runs/go1_walk/loss_curve.png checkpoints/go1_walk_loss_curve.png
  fi
  if [[ $names == *" go1_multiskill "* ]]; then
    $dl export runs/go1_multiskill --out checkpoints/go1_multiskill.onnx
    cp runs/go1_multiskill/loss_curve.png checkpoints/go1_multiskill_loss_curve.png
  fi
fi
for name in $names; do
  ckpt=checkpoints/$name.onnx
  if [[ $what == paper || $what == all ]]; then
    for seed in ${SEEDS:-0 1 2}; do  # seed 0 -> NAME.json, seed S -> NAME_seedS.json
      out=results/eval/$name$([[ $seed == 0 ]] || echo _seed$seed)
      $dl eval --policy checkpoint:$ckpt --suite paper --trials 10 --seed $seed \
        --json $out.json | tee $out.md
    done
  fi
  if [[ $what == transitions || $what == all ]]; then
    $dl eval --policy checkpoint:$ckpt --suite transitions --trials 5 --seed 0 \
      --plots results/eval/transitions_plots/$name \
      --json results/eval/${name}_transitions.json | tee results/eval/${name}_transitions.md
  fi
  if [[ $what == variant || $what == all ]]; then
    $dl eval --policy checkpoint:$ckpt --suite paper --trials 4 --seed 0 --model $variant \
      --json results/eval/${name}_variant.json | tee results/eval/${name}_variant.md
    for seed in 0 1; do  # seed 0 -> NAME_variant10.json, seed S -> NAME_variant10_seedS.json
      out=results/eval/${name}_variant10$([[ $seed == 0 ]] || echo _seed$seed)
      $dl eval --policy checkpoint:$ckpt --suite paper --trials 10 --seed $seed --model $variant \
        --json $out.json | tee $out.md
    done
  fi
  if [[ $what == zenoh || $what == all ]]; then  # a real server process, queried over Zenoh
    $dl eval --policy checkpoint:$ckpt --via zenoh --suite paper --trials 5 --seed 0 \
      --json results/eval/${name}_via_zenoh.json | tee results/eval/${name}_via_zenoh.md
  fi
  if [[ $what == census || $what == all ]]; then
    experts=$([[ $name == go1_multiskill ]] && echo trot,pace,bound,pronk || echo trot,pace)
    $dl diagnose modes $ckpt --experts $experts --resets 6 --draws 30 \
      --json results/eval/${name}_modes.json --plot results/eval/${name}_modes.png
  fi
done
