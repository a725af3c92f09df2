#!/usr/bin/env bash
# The shipped go1_multiskill: the 4 M run of multiskill_h16_4m.sh SEED resumed in place to 8 M
# samples, the walking default's lineage (train, then resume with twice the budget: the cosine LR
# restarts at half its peak), then evaluated on eval seeds 0-2. Run multiskill_h16_4m.sh SEED first.
set -euo pipefail
SAMPLES=8000000 EVAL_SEEDS="0 1 2" exec bash "$(dirname "$0")/multiskill_h16_4m.sh" "${1:-0}"
