#!/usr/bin/env bash
# The shipped DDPMs on the transitions suite again, eval seeds 0-2, after `eval` began keying each
# trial's sampling noise by its trial seed (README, "Sampling noise per trial"): their committed
# transitions files drew one noise stream per run, shared by the same trial index on every eval seed.
# Item 5 of issue 17 asks 100 % stability of both on this suite. Skips a file that exists.
#   bash results/eval/history/pertrial_noise/run.sh
set -euo pipefail
cd "$(dirname "$0")/../../../.."
export OMP_NUM_THREADS=1
out=results/eval/history/pertrial_noise
for name in go1_multiskill go1_walk; do
  for s in 0 1 2; do
    f=$out/${name}_transitions_seed$s
    [ -f $f.json ] && continue
    .venv/bin/diffuseloco eval --policy checkpoint:checkpoints/$name.onnx --suite transitions \
      --trials 5 --seed $s --json $f.json > $f.md
  done
done
