#!/usr/bin/env bash
# Does a longer budget help the h = 16 walk? The run of walk_h16_6m.sh (training seed 0, 6 M
# samples) resumed to 9 M and to 12 M, each in a copy of the run, one core each, and judged like
# the 6 M file: paper suite on eval seeds 0-2, the variant description on seed 0 (no hold), and
# the start census. The 6 M run is the retrain of this machine, not the shipped bytes (README,
# "Commands that produced the shipped checkpoints"), so it is evaluated here too as the baseline.
#   bash results/eval/history/walk_h16_budget.sh base|9|12
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
base=runs/walk_h16_s0  # written by walk_h16_6m.sh 0
variant=sim/assets/go1_variant_damped_soft.xml
[ -f $base/last.pt ] || bash $r/walk_h16_6m.sh 0

judge() {  # ONNX TAG
  for s in 0 1 2; do
    [ -f $r/${2}_seed$s.json ] || $dl eval --policy checkpoint:$1 --suite paper --trials 10 --seed $s \
        --json $r/${2}_seed$s.json > $r/${2}_seed$s.md
  done
  $dl eval --policy checkpoint:$1 --suite paper --trials 10 --seed 0 --model $variant \
      --json $r/${2}_variant10_seed0.json > $r/${2}_variant10_seed0.md
  $dl diagnose modes $1 --experts trot,pace --resets 6 --draws 30 --json $r/${2}_modes.json \
      --plot $r/${2}_modes.png
}

what=${1:?base, 9 or 12}
if [[ $what == base ]]; then
  # Its seed 0 is walk_h16_6m_s0_retrain_seed0.json, which walk_h16_6m.sh 0 wrote on this machine.
  judge $base/walk_h16_6m_s0.onnx walk_h16_6m_s0_retrain
  exit 0
fi
run=runs/walk_h16_s0_${what}m
[ -d $run ] || cp -r $base $run
recipe="--config small --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 60 --num-threads 1 --seed 0 --no-progress"
$dl train --data data/go1_walk_v6n.zarr --out $run --samples ${what}000000 $recipe  # resumes at 6 M
tag=walk_h16_${what}m_s0
$dl export $run --out $run/$tag.onnx
judge $run/$tag.onnx $tag
