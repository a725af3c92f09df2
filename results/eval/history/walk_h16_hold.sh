#!/usr/bin/env bash
# walk_h16_6m.sh SEED's checkpoint with the robot's heading hold (--heading-gain 1): the paper suite
# on eval seeds 0-2, 10 trials per goal, as results/eval/heading_hold/run.sh runs the shipped files.
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
seed=${1:-1}
tag=walk_h16_6m_s$seed
for s in 0 1 2; do
  .venv/bin/diffuseloco eval --policy checkpoint:runs/walk_h16_s$seed/$tag.onnx --suite paper --trials 10 \
      --seed $s --heading-gain 1 --json $r/${tag}_hold_seed$s.json > $r/${tag}_hold_seed$s.md
done
