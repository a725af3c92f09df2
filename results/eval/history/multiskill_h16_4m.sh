#!/usr/bin/env bash
# go1_multiskill's recipe on the four gaits with action noise (go1_skills_v6n) at 4 M samples, with
# a 16-token history (0.32 s, one bound or pace cycle) instead of 8: the comparison runs are
# results/eval/action_noise/multiskill_v6n_4m*.sh (h = 8, same data, budget and seeds).
# SAMPLES: the budget (a run directory with last.pt resumes); EVAL_SEEDS: the eval seeds.
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval/history
seed=${1:-0}
run=runs/multiskill_h16_s$seed
[ -d data/go1_skills_v6n.zarr ] || .venv/bin/diffuseloco collect --out data/go1_skills_v6n.zarr \
    --episode-time 5,15 --transitions 2000000 --workers ${WORKERS:-2} --seed 0 --action-noise 0.5
.venv/bin/diffuseloco train --data data/go1_skills_v6n.zarr --config small --out $run --history 16 \
    --samples ${SAMPLES:-4000000} --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 \
    --start-repeats 60 --num-threads 1 --seed $seed --no-progress
tag=multiskill_h16_$((${SAMPLES:-4000000} / 1000000))m_s$seed
.venv/bin/diffuseloco export $run --out $run/$tag.onnx
for s in ${EVAL_SEEDS:-0 1}; do
  .venv/bin/diffuseloco eval --policy checkpoint:$run/$tag.onnx --suite paper --trials 10 --seed $s \
      --json $r/${tag}_seed$s.json > $r/${tag}_seed$s.md
done
