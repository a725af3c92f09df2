#!/usr/bin/env bash
# After run.sh: (1) go1_walk with SAFE's exit blend at 0 against the default 5 (3 trials per speed,
# as results/eval/fault_walk.json), before the default can change; (2) the falls run.sh found at
# 0.7 m/s came before the server was back (in SAFE): go1_walk at 0.7 m/s on the same ten seeds,
# and go1_multiskill's seed 3 again, now with fall times. Real time; run on quiet cores.
#   bash results/eval/fault_reentry/walk_and_safe_falls.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=results/eval/fault_reentry
fw=".venv/bin/python -m scripts.fault_walk"
for r in 5 0; do
  $fw --checkpoint checkpoints/go1_walk.onnx --speeds 0.3,0.5,0.7 --trials 3 --reentry-ticks $r \
      --json $out/go1_walk_reentry$r.json
done
$fw --checkpoint checkpoints/go1_walk.onnx --speeds 0.7 --trials 7 --first-seed 3 \
    --json $out/go1_walk_0.7_seeds3-9.json
$fw --checkpoint checkpoints/go1_multiskill.onnx --speeds 0.7 --trials 1 --first-seed 3 \
    --json $out/go1_multiskill_0.7_seed3.json
