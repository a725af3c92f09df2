#!/usr/bin/env bash
# Question 6 (walk_handover_rule.md): the 1.5 x start-weighted walk recipe trained on
# data/go1_walk_handover.zarr (a third of the episodes begin under a learned policy, then the expert
# takes over) through the shipped lineage's budget, 3 M -> 6 M -> 12 M (training seed SEED, start
# copies START for trot and PACE for pace, set by the rule), then walk_580.sh. Question 7
# (walk_takeover_rule.md) runs it on other data: DATA=go1_walk_takeover NAME=takeover.
#   [THREADS=2] [DATA=go1_walk_handover] [NAME=handover] \
#     bash results/eval/history/walk_handover.sh SEED START PACE
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
start=${2:?start copies}
pace=${3:?pace start copies}
name=${NAME:-handover}
data=data/${DATA:-go1_walk_handover}.zarr
run=runs/walk_${name}_s$seed
tag=walk_h16_12m_${name}_s$seed
recipe="--config small --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3
  --start-repeats $start --start-expert-repeats pace=$pace --num-threads ${THREADS:-1} --seed $seed --no-progress"
if [ ! -f $run/last.pt ] || [ ! -d ${run}_12m ]; then
  $dl train --data $data --out $run --samples 3000000 $recipe
  $dl train --data $data --out $run --samples 6000000 $recipe  # resumes at 3 M
fi
[ -d ${run}_12m ] || cp -r $run ${run}_12m
$dl train --data $data --out ${run}_12m --samples 12000000 $recipe  # resumes at 6 M
[ -f ${run}_12m/$tag.onnx ] || $dl export ${run}_12m --out ${run}_12m/$tag.onnx
bash $r/walk_580.sh ${run}_12m/$tag.onnx $tag
