#!/usr/bin/env bash
# One multimodality ablation: train a `small` DDPM on the walking data with extra flags, export it,
# and run the start-plan census on it (then, with --eval, the paper suite).
#   bash scripts/ablation.sh NAME SAMPLES [train flags...]
#   e.g. bash scripts/ablation.sh sample_pred 1000000 --prediction sample
# Writes runs/ablations/NAME (the run), results/eval/ablations/NAME/{NAME.onnx is not kept,
# census.json, census.png, train_command.txt}. Set DATA to use another dataset, EVAL=1 to also run
# the paper suite (10 trials per goal), SEED for the training seed, CONFIG for another preset
# (e.g. small/no-rhc), EXPORT_FLAGS for the export (e.g. "--sampler ddim --steps 10").
set -euo pipefail
cd "$(dirname "$0")/.."
name=$1 samples=$2
shift 2
data=${DATA:-data/go1_walk_v5.zarr}
seed=${SEED:-0}
run=runs/ablations/$name
res=results/eval/ablations/$name
mkdir -p "$res"
cmd=(.venv/bin/diffuseloco train --data "$data" --config "${CONFIG:-small}" --out "$run" --samples "$samples"
     --lr 1e-3 --start-ticks ${START_TICKS:-25} --start-repeats ${START_REPEATS:-10} --num-threads 1 --seed "$seed" --no-progress "$@")
echo "${cmd[*]}" > "$res/train_command.txt"
"${cmd[@]}"
.venv/bin/diffuseloco export "$run" --out "$run/$name.onnx" ${EXPORT_FLAGS:-}
.venv/bin/diffuseloco diagnose modes "$run/$name.onnx" --experts trot,pace --resets 6 --draws 30 \
    --json "$res/census.json" --plot "$res/census.png" | tee "$res/census.txt"
if [[ "${EVAL:-0}" == 1 ]]; then
  OMP_NUM_THREADS=1 .venv/bin/diffuseloco eval --policy "checkpoint:$run/$name.onnx" --suite paper \
      --trials 10 --seed 1 --json "$res/paper.json" | tee "$res/paper.md"
fi
