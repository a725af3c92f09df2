#!/usr/bin/env bash
# Item 4: the walk's first plans blend trot and pace and resolve into trot in ~70 % of starts,
# although the data's starts are balanced (scripts/gait_commitment.py: the gait is set in the first
# second). This ablation reweights the start mixture the DDPM is trained on: the windows of the
# first 3 ticks after a (re)start keep 60 extra copies where trot acts at the target tick and get
# PACE extra copies (default 150, 2.5 x as many) where pace does (--start-expert-repeats). The
# expert id only sets how often a window is drawn; the policy never sees it. All else is the walk's
# h = 16 6 M recipe and lineage (walk_h16_6m.sh: go1_walk_v6n, 3 M then resumed to 6 M, training
# seed SEED). Evaluated on everything the shipped go1_walk has: the paper suite on eval seeds 0-6,
# the second description on 0-2, 40 starts into 0.7 m/s on eval seeds 3 and 4 (10 trials per goal,
# no hold), and the census. Question and rule: walk_start_pace_rule.md (written before the runs).
#   bash results/eval/history/walk_start_pace.sh SEED [PACE]
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
pace=${2:-150}
run=runs/walk_h16_startpace${pace}_s$seed
tag=walk_h16_6m_startpace${pace}_s$seed
[ -d data/go1_walk_v6n.zarr ] || $dl collect --out data/go1_walk_v6n.zarr --experts trot,pace \
    --episode-time 5,15 --transitions 1000000 --workers ${WORKERS:-2} --seed 0 --action-noise 0.5
recipe="--config small --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3
  --start-repeats 60 --start-expert-repeats pace=$pace --num-threads 1 --seed $seed --no-progress"
$dl train --data data/go1_walk_v6n.zarr --out $run --samples 3000000 $recipe
$dl train --data data/go1_walk_v6n.zarr --out $run --samples 6000000 $recipe  # resumes at 3 M
[ -f $run/$tag.onnx ] || $dl export $run --out $run/$tag.onnx
evaluate() {  # OUT_STEM ARGS...: one eval, skipped when its JSON exists
  local out=$1; shift
  [ -f $r/$out.json ] || $dl eval --policy checkpoint:$run/$tag.onnx "$@" \
      --json $r/$out.json > $r/$out.md
}
for s in 0 1 2; do evaluate ${tag}_seed$s --suite paper --trials 10 --seed $s; done
for s in 3 4; do evaluate ${tag}_start_forward_0.7_seed$s --goal 0.7,0,0.27 --trials 40 --seed $s; done
$dl diagnose modes $run/$tag.onnx --experts trot,pace --resets 6 --draws 30 \
    --json $r/${tag}_modes.json --plot $r/${tag}_modes.png
for s in 3 4 5 6; do evaluate ${tag}_seed$s --suite paper --trials 10 --seed $s; done
for s in 0 1 2; do
  evaluate ${tag}_variant10_seed$s --suite paper --trials 10 --seed $s --model sim/assets/go1_variant_damped_soft.xml
done
