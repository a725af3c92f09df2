#!/usr/bin/env bash
# The shipped DDPMs with the robot's stand hold (sim.stand_hold, --stand-after AFTER, default 1 s):
# the stands suite on eval seeds 0-2 (10 per schedule) and the transitions suite on eval seeds 0-2
# (5 per schedule). The same runs without the hold are the committed files the README cites
# (results/eval/stands/, results/eval/history/pertrial_noise/ and the shipped transitions files).
# Each run is skipped when its JSON exists.
#   [AFTER=1] bash results/eval/stand_hold/run.sh [NAMES...]   (default: go1_multiskill go1_walk)
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/stand_hold
after=${AFTER:-1}
for name in ${@:-go1_multiskill go1_walk}; do
  for suite in stands transitions; do
    for s in 0 1 2; do
      f=$out/${name}_${suite}_after${after}_seed$s
      [ -f $f.json ] || .venv/bin/diffuseloco eval --policy checkpoint:checkpoints/$name.onnx \
          --suite $suite --trials $([ $suite = stands ] && echo 10 || echo 5) --seed $s \
          --stand-after $after --json $f.json > $f.md
    done
  done
done
