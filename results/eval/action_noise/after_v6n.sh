#!/usr/bin/env bash
# Record of the commands run for this comparison (runs/go1_walk_v6n was then renamed runs/go1_walk).
# Waits for the action-noise walk run at 3 M, then exports it and runs the comparison evaluations.
set -uo pipefail
cd "$(dirname "$0")/../../.."
while pgrep -f "runs/train_walk_v6n.sh" >/dev/null; do sleep 20; done
export OMP_NUM_THREADS=1
r=results/eval/action_noise
.venv/bin/diffuseloco export runs/go1_walk_v6n --out runs/go1_walk_v6n/go1_walk_v6n_3m.onnx
ck=checkpoint:runs/go1_walk_v6n/go1_walk_v6n_3m.onnx
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s --json $r/walk_v6n_3m_seed$s.json > $r/walk_v6n_3m_seed$s.md
done
.venv/bin/diffuseloco eval --policy $ck --suite paper --trials 4 --seed 0 \
    --model sim/assets/go1_variant_damped_soft.xml --json $r/walk_v6n_3m_variant.json > $r/walk_v6n_3m_variant.md
.venv/bin/diffuseloco diagnose modes runs/go1_walk_v6n/go1_walk_v6n_3m.onnx --experts trot,pace --resets 6 --draws 30 \
    --json $r/walk_v6n_3m_census.json --plot $r/walk_v6n_3m_census.png > $r/walk_v6n_3m_census.txt
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy $ck --suite paper --trials 10 --seed $s --push --json $r/walk_v6n_3m_push_seed$s.json > $r/walk_v6n_3m_push_seed$s.md
done
