#!/usr/bin/env bash
# Question 17 (walk_d128_fresh_rule.md): the paper suite on eval seeds 20-24, which no result file had
# used, 10 trials per goal, no hold, for one walk checkpoint (250 trials). Shares the work with a second
# copy on the other core through claimed_eval.sh's locks.
#   bash results/eval/history/walk_d128_fresh.sh ONNX TAG
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
onnx=${1:?checkpoint}
tag=${2:?tag of the result files}
source $r/claimed_eval.sh
for s in 20 21 22 23 24; do evaluate ${tag}_fresh_seed$s --suite paper --trials 10 --seed $s; done
