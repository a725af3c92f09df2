#!/usr/bin/env bash
# go1_multiskill's recipe on the four-gait data with action noise, at its first budget (4 M samples),
# to compare with go1_multiskill at 4 M (36 of 50 stable, seed 0, results/eval/go1_multiskill_4m/).
set -uo pipefail
cd "$(dirname "$0")/../../.."
while pgrep -f "collect --out data/go1_skills_v6n.zarr" >/dev/null; do sleep 15; done
export OMP_NUM_THREADS=1
r=results/eval/action_noise
.venv/bin/diffuseloco train --data data/go1_skills_v6n.zarr --config small --out runs/go1_multiskill_v6n \
    --samples 4000000 --lr 1e-3 --prediction sample --dropout 0 --start-ticks 3 --start-repeats 60 \
    --num-threads 1 --seed 0 --no-progress
.venv/bin/diffuseloco export runs/go1_multiskill_v6n --out runs/go1_multiskill_v6n/multiskill_v6n_4m.onnx
ck=checkpoint:runs/go1_multiskill_v6n/multiskill_v6n_4m.onnx
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s \
      --json $r/multiskill_v6n_4m_seed$s.json > $r/multiskill_v6n_4m_seed$s.md &
done
wait
