#!/usr/bin/env bash
# The 580 trials of walk_start_pace_rule.md's question 2 and the start census for one walk
# checkpoint: paper suite eval seeds 0-6, the second description on eval seeds 0-2, 40 starts into
# 0.7 m/s on eval seeds 3 and 4 (10 trials per goal, no hold), then `diagnose modes`. Each eval is
# skipped when its JSON exists (an interrupted run resumes; delete a stale OUT.lock folder first) or
# when another copy of this script holds its OUT.lock, so two copies share the work on two cores.
#   bash results/eval/history/walk_580.sh ONNX TAG
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
onnx=${1:?checkpoint}
tag=${2:?tag of the result files}
source $r/claimed_eval.sh
for s in 3 4; do evaluate ${tag}_start_forward_0.7_seed$s --goal 0.7,0,0.27 --trials 40 --seed $s; done
for s in 0 1 2 3 4 5 6; do evaluate ${tag}_seed$s --suite paper --trials 10 --seed $s; done
for s in 0 1 2; do
  evaluate ${tag}_variant10_seed$s --suite paper --trials 10 --seed $s --model sim/assets/go1_variant_damped_soft.xml
done
if claim ${tag}_modes; then
  $dl diagnose modes $onnx --experts trot,pace --resets 6 --draws 30 \
      --json $r/${tag}_modes.json --plot $r/${tag}_modes.png
  rmdir $r/${tag}_modes.lock
fi
