#!/usr/bin/env bash
# Does SAFE's 5-tick exit blend bias the four-gait policy's gait after a lost link, as the stand
# hold's blend did (docs/results.md, "The stand hold")? The server is SIGKILLed under the walking
# go1_multiskill and restarted (scripts/fault_walk.py), with SAFE's exit blend at 5 ticks (the
# default) and at 0; 5 trials per speed, randomized dynamics, real time. Run on quiet cores.
#   bash results/eval/fault_reentry/run.sh FIRST_SEED    # 0 (files ..._reentryR.json), then 5
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=results/eval/fault_reentry
first=${1:-0}
for r in 5 0; do
  .venv/bin/python -m scripts.fault_walk --checkpoint checkpoints/go1_multiskill.onnx \
      --speeds 0.3,0.5,0.7 --trials 5 --first-seed $first --reentry-ticks $r \
      --json $out/go1_multiskill_reentry$r$([[ $first == 0 ]] || echo _seeds$first).json
done
