#!/usr/bin/env bash
# How often the shipped checkpoints fall starting into forward_0.7 from the stand: 40 trials per
# eval seed on seeds 3 and 4 (not used by any other result), no heading hold. The paper suite's
# forward_0.7 falls of go1_walk came at 1.2-1.3 s, before the hold acts (results/eval/heading_hold/).
# Args: ONNX files (default: the two shipped DDPMs).
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/startup_falls
for ck in ${@:-checkpoints/go1_walk.onnx checkpoints/go1_multiskill.onnx}; do
  name=$(basename $ck .onnx)
  for s in 3 4; do
    .venv/bin/diffuseloco eval --policy checkpoint:$ck --goal 0.7,0,0.27 \
        --trials 40 --seed $s --json $out/${name}_forward_0.7_seed$s.json > $out/${name}_forward_0.7_seed$s.md
  done
done
