#!/usr/bin/env bash
# safe_blend.sh found go1_walk up in 10 of 10 kills at 0.7 m/s with SAFE's stand_blend_ticks 10
# (25: 8; 50: 6; 100: 3) on seeds 0-9, chosen on those seeds. Checked here on seeds not used to
# choose it: go1_walk at 0.7 m/s on seeds 10-19, and go1_multiskill at 0.3 / 0.5 / 0.7 m/s on
# seeds 10-14, each with 10 and with 25 ticks (SAFE's exit blend 0). Real time; quiet cores.
#   bash results/eval/fault_reentry/safe_blend_check.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=results/eval/fault_reentry
fw=".venv/bin/python -m scripts.fault_walk --reentry-ticks 0"
for b in 10 25; do
  $fw --checkpoint checkpoints/go1_walk.onnx --speeds 0.7 --trials 10 --first-seed 10 \
      --stand-blend-ticks $b --json $out/go1_walk_0.7_seeds10-19_standblend$b.json
  $fw --checkpoint checkpoints/go1_multiskill.onnx --speeds 0.3,0.5,0.7 --trials 5 --first-seed 10 \
      --stand-blend-ticks $b --json $out/go1_multiskill_seeds10-14_standblend$b.json
done
