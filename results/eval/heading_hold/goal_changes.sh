#!/usr/bin/env bash
# Question 18 (goal_changes_rule.md): the goal_changes suite, eval seeds 0-2, 5 per schedule, for each
# shipped DDPM with the robot's two holds (stand hold after 1 s, heading hold at gain 1) and with the
# stand hold alone. Each run is skipped when its JSON exists.
#   [GAINS="1 0"] bash results/eval/heading_hold/goal_changes.sh [NAMES...]   (default: both DDPMs)
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/heading_hold
for name in ${@:-go1_walk go1_multiskill}; do
  for gain in ${GAINS:-1 0}; do
    for s in 0 1 2; do
      f=$out/${name}_goal_changes_heading${gain}_seed$s
      [ -f $f.json ] || .venv/bin/diffuseloco eval --policy checkpoint:checkpoints/$name.onnx \
          --suite goal_changes --trials 5 --seed $s --stand-after 1 --heading-gain $gain \
          --json $f.json > $f.md
    done
  done
done
