#!/usr/bin/env bash
# A checkpoint on eval seeds no table had used before it was chosen: the paper suite on seeds 5
# and 6, the second description on seed 2 (10 trials per goal, no hold) and 40 starts into
# 0.7 m/s on seed 5, into fresh_TAG_*. STARTS=0 leaves the starts out. Existing files are kept.
#   bash results/eval/history/fresh_seeds.sh ONNX TAG
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
ck=checkpoint:${1:?ONNX} tag=fresh_${2:?TAG}
for s in 5 6; do
  [ -f $r/${tag}_seed$s.json ] || $dl eval --policy $ck --suite paper --trials 10 --seed $s \
      --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
done
[ -f $r/${tag}_variant10_seed2.json ] || $dl eval --policy $ck --suite paper --trials 10 --seed 2 \
    --model sim/assets/go1_variant_damped_soft.xml --json $r/${tag}_variant10_seed2.json \
    > $r/${tag}_variant10_seed2.md
[[ ${STARTS:-1} == 0 || -f $r/${tag}_start_forward_0.7_seed5.json ]] || $dl eval --policy $ck \
    --goal 0.7,0,0.27 --trials 40 --seed 5 --json $r/${tag}_start_forward_0.7_seed5.json \
    > $r/${tag}_start_forward_0.7_seed5.md
