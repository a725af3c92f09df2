#!/usr/bin/env bash
# Does a longer budget help go1_multiskill, as it helped the h = 16 walk (6 M -> 12 M)? The
# 8 M file's recipe (multiskill_h16_4m.sh / _8m.sh: go1_skills_v6n, small, h = 16, training seed
# SEED) trained to 8 M on this machine in one cosine, then resumed in a copy of its run to M
# million samples (the cosine LR restarts where the longer schedule is at 8 M), judged like the
# shipped file: paper suite on eval seeds 0-2, the second description (seeds 0 and 1, no hold)
# and the start census.
# Both ranks of a 2-process data-parallel run (torchrun, gloo, one thread each) use the two cores;
# 128 windows per rank keep the recipe's 256 per optimizer step, so the step count, LR schedule
# and EMA match the one-process recipe (each rank draws its own shard of every epoch's order).
# RANKS=1 trains (or resumes) in one process instead, leaving a core for evaluations.
#   bash results/eval/history/multiskill_h16_ddp.sh train8 [SEED]      8 M in runs/multiskill_h16_sSEED_ddp
#   bash results/eval/history/multiskill_h16_ddp.sh resume M [SEED]    copy, then resume to M million
#     FROM=12 resumes a copy of the 12 M run instead of the 8 M one (the default)
#   bash results/eval/history/multiskill_h16_ddp.sh cosine M [SEED]    M million in one cosine, no resume
#   bash results/eval/history/multiskill_h16_ddp.sh judge M [SEED] [cosine]    M = 8 judges the 8 M run
#   bash results/eval/history/multiskill_h16_ddp.sh heldout M [SEED] [cosine]  eval seeds 3-4, starts into 0.7
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
variant=sim/assets/go1_variant_damped_soft.xml
what=${1:?train8, resume M, judge M or heldout M}
if [[ $what == train8 ]]; then m=8 seed=${2:-0}; else m=${2:?budget in millions} seed=${3:-0}; fi
base=runs/multiskill_h16_s${seed}_ddp
[ -d data/go1_skills_v6n.zarr ] || $dl collect --out data/go1_skills_v6n.zarr \
    --episode-time 5,15 --transitions 2000000 --workers 2 --seed 0 --action-noise 0.5
recipe="--data data/go1_skills_v6n.zarr --config small --history 16 --lr 1e-3 --prediction sample
  --dropout 0 --start-ticks 3 --start-repeats 60 --num-threads 1 --seed $seed --no-progress
  --batch-size $((256 / ${RANKS:-2}))"

train() {  # RUN SAMPLES
  if [[ ${RANKS:-2} == 1 ]]; then
    $dl train --out "$1" --samples "$2" $recipe
  else
    .venv/bin/torchrun --standalone --nproc_per_node 2 -m diffuseloco_cli.main train --out "$1" \
        --samples "$2" $recipe
  fi
}

judge() {  # ONNX TAG
  for s in 0 1 2; do
    [ -f $r/${2}_seed$s.json ] || $dl eval --policy checkpoint:$1 --suite paper --trials 10 \
        --seed $s --json $r/${2}_seed$s.json > $r/${2}_seed$s.md
  done
  for s in 0 1; do
    [ -f $r/${2}_variant10_seed$s.json ] || $dl eval --policy checkpoint:$1 --suite paper \
        --trials 10 --seed $s --model $variant --json $r/${2}_variant10_seed$s.json \
        > $r/${2}_variant10_seed$s.md
  done
  $dl diagnose modes $1 --experts trot,pace,bound,pronk --resets 6 --draws 30 \
      --json $r/${2}_modes.json --plot $r/${2}_modes.png
}

run=$base$([[ $m == 8 ]] || echo _${m}m)
tag=multiskill_h16_${m}m_s${seed}_ddp
if [[ $what == cosine || ${4:-} == cosine ]]; then
  run=runs/multiskill_h16_s${seed}_${m}m_cosine
  tag=multiskill_h16_${m}m_s${seed}_cosine
fi
case $what in
  train8) train $run 8000000 ;;
  cosine) train $run ${m}000000 ;;
  resume) from=$base$([[ ${FROM:-8} == 8 ]] || echo _${FROM}m)
    [ -d $run ] || cp -r $from $run
    train $run ${m}000000 ;;  # resumes where the copied run stopped
  judge) judge $run/$tag.onnx $tag ;;
  heldout) for s in 3 4; do  # the eval seeds of no other table, and 40 starts into 0.7 m/s on each
      $dl eval --policy checkpoint:$run/$tag.onnx --suite paper --trials 10 --seed $s \
          --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
      $dl eval --policy checkpoint:$run/$tag.onnx --goal 0.7,0,0.27 --trials 40 --seed $s \
          --json $r/${tag}_start_forward_0.7_seed$s.json > $r/${tag}_start_forward_0.7_seed$s.md
    done ;;
  *) echo "unknown step $what" >&2; exit 2 ;;
esac
[[ $what == judge || $what == heldout ]] || $dl export $run --out $run/$tag.onnx
