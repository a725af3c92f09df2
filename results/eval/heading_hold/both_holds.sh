#!/usr/bin/env bash
# Question 16 (default_rule.md): the robot client's two holds together, the stand hold after 1 s and
# the heading hold at gain 1, on the transitions suite, eval seeds 0-2, 5 per schedule, for each
# shipped DDPM. The stand hold alone on the same schedules: results/eval/stand_hold/. Each run is
# skipped when its JSON exists.
#   bash results/eval/heading_hold/both_holds.sh [NAMES...]   (default: go1_walk go1_multiskill)
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/heading_hold
for name in ${@:-go1_walk go1_multiskill}; do
  for s in 0 1 2; do
    f=$out/${name}_transitions_both_holds_seed$s
    [ -f $f.json ] || .venv/bin/diffuseloco eval --policy checkpoint:checkpoints/$name.onnx \
        --suite transitions --trials 5 --seed $s --stand-after 1 --heading-gain 1 \
        --json $f.json > $f.md
  done
done
