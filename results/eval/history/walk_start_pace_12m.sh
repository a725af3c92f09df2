#!/usr/bin/env bash
# walk_start_pace.sh's 6 M run (training seed SEED) copied and resumed to 12 M, as the shipped
# go1_walk's 6 M run was (walk_h16_budget.sh 12), and evaluated on the 580 trials of question 2
# (paper suite eval seeds 0-6, second description 0-2, 40 starts into 0.7 m/s on eval seeds 3-4)
# and the census. Question 3 in walk_start_pace_rule.md (written before this script ran).
#   bash results/eval/history/walk_start_pace_12m.sh SEED [PACE]
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
pace=${2:-150}
base=runs/walk_h16_startpace${pace}_s$seed  # written by walk_start_pace.sh SEED PACE
run=${base}_12m
tag=walk_h16_12m_startpace${pace}_s$seed
[ -f $base/last.pt ] || bash $r/walk_start_pace.sh $seed $pace
[ -d $run ] || cp -r $base $run
recipe="--config small --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3
  --start-repeats 60 --start-expert-repeats pace=$pace --num-threads 1 --seed $seed --no-progress"
$dl train --data data/go1_walk_v6n.zarr --out $run --samples 12000000 $recipe  # resumes at 6 M
[ -f $run/$tag.onnx ] || $dl export $run --out $run/$tag.onnx
evaluate() {  # OUT_STEM ARGS...: one eval, skipped when its JSON exists
  local out=$1; shift
  [ -f $r/$out.json ] || $dl eval --policy checkpoint:$run/$tag.onnx "$@" \
      --json $r/$out.json > $r/$out.md
}
for s in 3 4; do evaluate ${tag}_start_forward_0.7_seed$s --goal 0.7,0,0.27 --trials 40 --seed $s; done
for s in 0 1 2 3 4 5 6; do evaluate ${tag}_seed$s --suite paper --trials 10 --seed $s; done
for s in 0 1 2; do
  evaluate ${tag}_variant10_seed$s --suite paper --trials 10 --seed $s --model sim/assets/go1_variant_damped_soft.xml
done
$dl diagnose modes $run/$tag.onnx --experts trot,pace --resets 6 --draws 30 \
    --json $r/${tag}_modes.json --plot $r/${tag}_modes.png
