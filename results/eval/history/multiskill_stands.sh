#!/usr/bin/env bash
# Question 13 (multiskill_stands_rule.md): go1_multiskill's recipe on data/go1_skills_stands.zarr with
# START start copies for every gait, training seed SEED: question 9's training, export and 665
# trials (multiskill_instride.sh on this data), then the stands suite on eval seeds 0-2. Two copies
# (one with SKIP_TRAIN=1) share the evaluations on two cores, as in multiskill_instride.sh.
#   [SKIP_TRAIN=1] bash results/eval/history/multiskill_stands.sh SEED START
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
start=${2:?start copies}
DATA=go1_skills_stands NAME=stands bash $r/multiskill_instride.sh $seed $start
onnx=runs/multiskill_stands_s$seed/multiskill_h16_12m_stands_s$seed.onnx
source $r/claimed_eval.sh
for s in 0 1 2; do
  evaluate multiskill_h16_12m_stands_s${seed}_stands_seed$s --suite stands --trials 10 --seed $s
done
