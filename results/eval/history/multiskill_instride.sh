#!/usr/bin/env bash
# Question 9 (multiskill_instride_rule.md): question 8's in-stride handover data on four gaits.
# go1_multiskill's recipe (small, h = 16, 12 M samples in one cosine, batch 256, one thread) trained
# on data/go1_skills_instride.zarr with START start copies (set by the rule's dose; PACE, if given,
# for pace instead), training seed SEED, then the 665 trials rule 3 judged the shipped file on:
# paper suite eval seeds 0-6, the second description on eval seeds 0-2, 40 starts into 0.7 m/s on eval seeds 3-5 (10
# trials per goal, no hold), the transitions suite on eval seeds 0-2 (5 per schedule) and the
# four-gait start census. Each eval is skipped when its JSON exists or when another copy of this
# script holds its OUT.lock folder (an interrupted copy leaves one: delete it), so a copy started
# with SKIP_TRAIN=1 shares the evaluations of a finished run on the second core.
# Question 13 (multiskill_stands_rule.md) runs it on other data: DATA=go1_skills_stands NAME=stands.
# Question 14 (multiskill_d128_rule.md) on another network: CONFIG=walk (the preset), SAMPLES (the
# budget, default 12 M, named in the tag in millions), RANKS=2 (both cores in one data-parallel run,
# torchrun and gloo, 128 windows per rank so each optimizer step still sees 256).
#   [SKIP_TRAIN=1] [DATA=go1_skills_instride] [NAME=instride] [CONFIG=small] [SAMPLES=12000000] \
#     [RANKS=1] bash results/eval/history/multiskill_instride.sh SEED START [PACE]
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
start=${2:?start copies}
pace=${3:+--start-expert-repeats pace=$3}
name=${NAME:-instride}
samples=${SAMPLES:-12000000}
ranks=${RANKS:-1}
run=runs/multiskill_${name}_s$seed
tag=multiskill_h16_$((samples / 1000000))m_${name}_s$seed
onnx=$run/$tag.onnx
if [[ ${SKIP_TRAIN:-0} != 1 ]]; then
  train=("$dl" train)
  [[ $ranks == 1 ]] || train=(.venv/bin/torchrun --standalone --nproc_per_node "$ranks" -m diffuseloco_cli.main train)
  "${train[@]}" --data data/${DATA:-go1_skills_instride}.zarr --out $run --samples $samples \
      --config ${CONFIG:-small} --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 \
      --start-repeats $start $pace --batch-size $((256 / ranks)) --num-threads 1 --seed $seed --no-progress
  [ -f $onnx ] || $dl export $run --out $onnx
fi
source $r/claimed_eval.sh
for s in 3 4 5; do evaluate ${tag}_start_forward_0.7_seed$s --goal 0.7,0,0.27 --trials 40 --seed $s; done
for s in 0 1 2; do evaluate ${tag}_transitions_seed$s --suite transitions --trials 5 --seed $s; done
for s in 0 1 2 3 4 5 6; do evaluate ${tag}_seed$s --suite paper --trials 10 --seed $s; done
for s in 0 1 2; do
  evaluate ${tag}_variant10_seed$s --suite paper --trials 10 --seed $s --model sim/assets/go1_variant_damped_soft.xml
done
if claim ${tag}_modes; then
  $dl diagnose modes $onnx --experts trot,pace,bound,pronk --resets 6 --draws 30 \
      --json $r/${tag}_modes.json --plot $r/${tag}_modes.png
  rmdir $r/${tag}_modes.lock
fi
