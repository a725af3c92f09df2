#!/usr/bin/env bash
# Question 4 of walk_start_pace_rule.md (walk_start_pace_mid_rule.md): the start-window weighting
# at a smaller dose, pace starts PACE extra copies (default 90, 1.5 x trot's 60) instead of 150,
# trained straight through the shipped lineage's budget: 3 M, resumed to 6 M (walk_start_pace.sh's
# recipe, its 6 M evaluations skipped to save a core), then walk_start_pace_12m.sh SEED PACE copies
# and resumes it to 12 M and runs the 580 trials and the census.
#   bash results/eval/history/walk_start_pace_mid.sh SEED [PACE]
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
pace=${2:-90}
run=runs/walk_h16_startpace${pace}_s$seed
recipe="--config small --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3
  --start-repeats 60 --start-expert-repeats pace=$pace --num-threads 1 --seed $seed --no-progress"
if [ ! -f $run/last.pt ] || [ ! -d ${run}_12m ]; then
  $dl train --data data/go1_walk_v6n.zarr --out $run --samples 3000000 $recipe
  $dl train --data data/go1_walk_v6n.zarr --out $run --samples 6000000 $recipe  # resumes at 3 M
fi
bash $r/walk_start_pace_12m.sh $seed $pace
