#!/usr/bin/env bash
# What shipping checkpoints/candidates/go1_walk_h16_s0.onnx as the walking default would still need
# measured, beyond walk_h16_6m.sh 0 and walk_h16_hold.sh 0: the second description at 10 trials per
# goal on eval seeds 0 and 1, the transitions suite (5 per schedule) and pushes (10 per goal).
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
ck=checkpoint:checkpoints/candidates/go1_walk_h16_s0.onnx
tag=walk_h16_6m_s0
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s \
      --model sim/assets/go1_variant_damped_soft.xml --json $r/${tag}_variant10_seed$s.json > $r/${tag}_variant10_seed$s.md
done
.venv/bin/diffuseloco eval --policy $ck --suite transitions --trials 5 --seed 0 \
    --json $r/${tag}_transitions.json > $r/${tag}_transitions.md
.venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed 0 --push \
    --json $r/${tag}_push_seed0.json > $r/${tag}_push_seed0.md
