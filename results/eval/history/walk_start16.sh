#!/usr/bin/env bash
# Item 4's trot bias is set in a trial's first second (scripts/gait_commitment.py), where the
# 16-token history still holds mostly the padded stand. The recipe oversamples only the windows of
# the first 3 ticks after a (re)start (--start-ticks 3 --start-repeats 60). This ablation spreads
# the same number of extra copies over the first 16 ticks, the history's length (--start-ticks 16
# --start-repeats 11: 16 x 12 vs 3 x 61 window copies per restart), all else the walk's h = 16 6 M
# recipe and lineage (walk_h16_6m.sh: go1_walk_v6n, 3 M then resumed to 6 M, training seed SEED),
# and evaluates what its controls were evaluated on: the paper suite on eval seeds 0-2 and 40
# starts into 0.7 m/s on each of eval seeds 3 and 4, 10 trials per goal, no hold, and the census.
# Controls: walk_h16_6m_s0_retrain_* (training seed 0, this machine), walk_h16_6m_s1_* (seed 1).
#   bash results/eval/history/walk_start16.sh SEED
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
run=runs/walk_h16_start16_s$seed
tag=walk_h16_6m_start16_s$seed
[ -d data/go1_walk_v6n.zarr ] || $dl collect --out data/go1_walk_v6n.zarr --experts trot,pace \
    --episode-time 5,15 --transitions 1000000 --workers ${WORKERS:-2} --seed 0 --action-noise 0.5
recipe="--config small --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 16
  --start-repeats 11 --num-threads 1 --seed $seed --no-progress"
$dl train --data data/go1_walk_v6n.zarr --out $run --samples 3000000 $recipe
$dl train --data data/go1_walk_v6n.zarr --out $run --samples 6000000 $recipe  # resumes at 3 M
$dl export $run --out $run/$tag.onnx
for s in 0 1 2; do
  [ -f $r/${tag}_seed$s.json ] || $dl eval --policy checkpoint:$run/$tag.onnx --suite paper \
      --trials 10 --seed $s --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
done
for s in 3 4; do
  [ -f $r/${tag}_start_forward_0.7_seed$s.json ] || $dl eval --policy checkpoint:$run/$tag.onnx \
      --goal 0.7,0,0.27 --trials 40 --seed $s --json $r/${tag}_start_forward_0.7_seed$s.json \
      > $r/${tag}_start_forward_0.7_seed$s.md
done
$dl diagnose modes $run/$tag.onnx --experts trot,pace --resets 6 --draws 30 \
    --json $r/${tag}_modes.json --plot $r/${tag}_modes.png
