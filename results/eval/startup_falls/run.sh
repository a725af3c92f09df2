#!/usr/bin/env bash
# How often the shipped checkpoints fall starting into forward_0.7 from the stand: 40 trials per
# eval seed on seeds 3 and 4 (not used by any other result), no heading hold. The paper suite's
# forward_0.7 falls of go1_walk came at 1.2-1.3 s, before the hold acts (results/eval/heading_hold/).
# Args: ONNX files (default: the two shipped DDPMs). GAIN=1 runs them with the heading hold
# (--heading-gain 1, files *_hold_*): the start-up is the same, the gait after 2 s may not be.
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/startup_falls
gain=${GAIN:-0}
tag=$([[ $gain == 0 ]] || echo _hold)
for ck in ${@:-checkpoints/go1_walk.onnx checkpoints/go1_multiskill.onnx}; do
  name=$(basename $ck .onnx)
  for s in 3 4; do
    .venv/bin/diffuseloco eval --policy checkpoint:$ck --goal 0.7,0,0.27 --heading-gain $gain \
        --trials 40 --seed $s --json $out/${name}${tag}_forward_0.7_seed$s.json > $out/${name}${tag}_forward_0.7_seed$s.md
  done
done
