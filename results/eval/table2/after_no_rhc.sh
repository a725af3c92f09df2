#!/usr/bin/env bash
# Waits for the no-RHC run, then evaluates it and trains the DDIM-100/10 row the same way.
set -uo pipefail
cd "$(dirname "$0")/../../.."
while pgrep -f "results/eval/table2/train.sh no_rhc" >/dev/null; do sleep 20; done
export OMP_NUM_THREADS=1
bash results/eval/table2/train.sh ddim100_10 small --train-steps 100 > runs/table2/ddim100_10.log 2>&1 &
.venv/bin/diffuseloco export runs/table2/no_rhc --out runs/table2/no_rhc/no_rhc.onnx
mkdir -p results/eval/table2
.venv/bin/diffuseloco diagnose modes runs/table2/no_rhc/no_rhc.onnx --experts trot,pace --resets 6 --draws 30 \
    --json results/eval/table2/no_rhc_census.json > results/eval/table2/no_rhc_census.txt
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy checkpoint:runs/table2/no_rhc/no_rhc.onnx --suite paper --trials 10 \
      --seed $s --json results/eval/table2/no_rhc_seed$s.json > results/eval/table2/no_rhc_seed$s.md
done
wait
.venv/bin/diffuseloco export runs/table2/ddim100_10 --out runs/table2/ddim100_10/ddim100_10.onnx --sampler ddim --steps 10
.venv/bin/diffuseloco diagnose modes runs/table2/ddim100_10/ddim100_10.onnx --experts trot,pace --resets 6 --draws 30 \
    --json results/eval/table2/ddim100_10_census.json > results/eval/table2/ddim100_10_census.txt
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy checkpoint:runs/table2/ddim100_10/ddim100_10.onnx --suite paper --trials 10 \
      --seed $s --json results/eval/table2/ddim100_10_seed$s.json > results/eval/table2/ddim100_10_seed$s.md
done
