#!/usr/bin/env bash
# The shipped DDPMs on paper-suite eval seeds that no other table of the README uses (3 and 4, the
# start-up check's seeds, here on all five goals), 10 trials per goal, no heading hold: a check
# that the tables' seeds 0-2 were not picked to flatter. Args: checkpoint names.
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/held_out_seeds
for name in ${@:-go1_walk go1_multiskill}; do
  for s in ${SEEDS:-3 4}; do
    .venv/bin/diffuseloco eval --policy checkpoint:checkpoints/$name.onnx --suite paper --trials 10 \
        --seed $s --json $out/${name}_seed$s.json > $out/${name}_seed$s.md
  done
done
