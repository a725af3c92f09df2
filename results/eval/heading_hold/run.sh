#!/usr/bin/env bash
# The shipped checkpoints with the robot's heading hold (sim.heading_hold, --heading-gain 1): the
# paper suite on eval seeds 0-2 (nominal description, randomized dynamics), the second description
# (sim/assets/go1_variant_damped_soft.xml) on eval seeds 0 and 1, 10 trials per goal; the
# transitions suite, 5 per schedule; through a real server over Zenoh, 5 per goal. The same runs
# without the hold are the committed files that summary.py names.
# Args: checkpoint names (default: both shipped DDPMs).
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/heading_hold
gain=${GAIN:-1}
for name in ${@:-go1_walk go1_multiskill}; do
  ck=checkpoint:checkpoints/$name.onnx
  for s in 0 1; do
    .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s --heading-gain $gain \
        --model sim/assets/go1_variant_damped_soft.xml \
        --json $out/${name}_variant_seed$s.json > $out/${name}_variant_seed$s.md
  done
  for s in 0 1 2; do
    .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s --heading-gain $gain \
        --json $out/${name}_seed$s.json > $out/${name}_seed$s.md
  done
  .venv/bin/diffuseloco eval --policy $ck --suite transitions --trials 5 --seed 0 --heading-gain $gain \
      --json $out/${name}_transitions.json > $out/${name}_transitions.md
  .venv/bin/diffuseloco eval --policy $ck --via zenoh --suite paper --trials 5 --seed 0 \
      --heading-gain $gain --json $out/${name}_via_zenoh.json > $out/${name}_via_zenoh.md
done
