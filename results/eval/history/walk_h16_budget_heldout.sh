#!/usr/bin/env bash
# The budget candidates of walk_h16_budget.sh on what they were not chosen on: the paper suite on
# eval seeds 3 and 4, and 80 starts into forward_0.7 (40 each on seeds 3 and 4, as
# results/eval/startup_falls/run.sh runs the shipped files), no hold.
#   bash results/eval/history/walk_h16_budget_heldout.sh 9|12|6   (6: the 6 M retrain)
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
what=${1:?9, 12 or 6}
if [[ $what == 6 ]]; then onnx=runs/walk_h16_s0/walk_h16_6m_s0.onnx tag=walk_h16_6m_s0_retrain
else onnx=runs/walk_h16_s0_${what}m/walk_h16_${what}m_s0.onnx tag=walk_h16_${what}m_s0; fi
for s in 3 4; do
  $dl eval --policy checkpoint:$onnx --suite paper --trials 10 --seed $s \
      --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
  $dl eval --policy checkpoint:$onnx --goal 0.7,0,0.27 --trials 40 --seed $s \
      --json $r/${tag}_start_forward_0.7_seed$s.json > $r/${tag}_start_forward_0.7_seed$s.md
done
