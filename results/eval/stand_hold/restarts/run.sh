#!/usr/bin/env bash
# The stand hold's release, with and without a blend (sim.stand_hold, reentry_ticks): go1_multiskill
# walks 5 s at 0.5 m/s, stops 4 s (held after 1 s) and walks 4 s again, 30 trials per eval seed
# (scripts/restart_probe.py), on eval seeds 3 and 4, with 5 blended ticks (the hold's default until
# 2026-12-24 20:00) and with none (the default since); seed 3 also without the hold.
# Each run is skipped when its JSON exists; `summary.py *.json` prints the resumed gaits.
set -euo pipefail
cd "$(dirname "$0")/../../../.."
export OMP_NUM_THREADS=1
out=results/eval/stand_hold/restarts
probe() { [ -f $out/$1.json ] || .venv/bin/python scripts/restart_probe.py \
    checkpoint:checkpoints/go1_multiskill.onnx --stops 4 --trials 30 "${@:2}" --json $out/$1.json; }
probe go1_multiskill_nohold_seed3 --seed 3
for s in 3 4; do
  for r in 5 0; do probe go1_multiskill_reentry${r}_seed$s --seed $s --stand-after 1 --reentry-ticks $r; done
done
