#!/usr/bin/env bash
# Question 15 (walk_d128_rule.md): the `walk` preset (d = 128, 6 layers) on go1_walk's recipe and data
# (go1_walk_instride, h = 16, sample prediction, 78 start copies for trot and pace) in one cosine of
# SAMPLES (default 8 M) on RANKS data-parallel ranks (default 2: torchrun and gloo, 256 / RANKS windows
# per rank so each optimizer step still sees 256), training seed SEED; resumable from the run's
# last.pt. Then walk_580.sh's 580 trials and census and the transitions suite on eval seeds 0 and 1
# (5 per schedule). A copy started with SKIP_TRAIN=1 after the export shares the evaluations.
#   [SKIP_TRAIN=1] [SAMPLES=8000000] [RANKS=2] bash results/eval/history/walk_d128.sh SEED
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
dl=.venv/bin/diffuseloco
seed=${1:?training seed}
samples=${SAMPLES:-8000000}
ranks=${RANKS:-2}
run=runs/walk_d128_s$seed
tag=walk_h16_$((samples / 1000000))m_d128_s$seed
onnx=$run/$tag.onnx
if [[ ${SKIP_TRAIN:-0} != 1 ]]; then
  train=("$dl" train)
  [[ $ranks == 1 ]] || train=(.venv/bin/torchrun --standalone --nproc_per_node "$ranks" -m diffuseloco_cli.main train)
  "${train[@]}" --data data/go1_walk_instride.zarr --out $run --samples $samples --config walk \
      --history 16 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 78 \
      --start-expert-repeats pace=78 --batch-size $((256 / ranks)) --num-threads 1 --seed $seed --no-progress
  [ -f $onnx ] || $dl export $run --out $onnx
fi
bash $r/walk_580.sh $onnx $tag
source $r/claimed_eval.sh
for s in 0 1; do evaluate ${tag}_transitions_seed$s --suite transitions --trials 5 --seed $s; done
