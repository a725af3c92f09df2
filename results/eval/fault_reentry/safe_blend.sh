#!/usr/bin/env bash
# The SAFE falls at 0.7 m/s (walk_and_safe_falls.sh: go1_walk fell on seeds 3 and 5 about 1.1 s
# after the kill, before the server was back): does a slower move to the stand pose (SAFE's
# stand_blend_ticks 50 and 100 against the default 25) keep the robot up? It did not, so then a
# faster one (10 and 5). go1_walk at 0.7 m/s on seeds 0-9, with SAFE's exit blend at 0. Real
# time; run on quiet cores.
#   bash results/eval/fault_reentry/safe_blend.sh; BLENDS="10 5" bash results/eval/fault_reentry/safe_blend.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
out=results/eval/fault_reentry
for b in ${BLENDS:-50 100}; do
  .venv/bin/python -m scripts.fault_walk --checkpoint checkpoints/go1_walk.onnx --speeds 0.7 \
      --trials 10 --reentry-ticks 0 --stand-blend-ticks $b --json $out/go1_walk_0.7_standblend$b.json
done
