#!/usr/bin/env bash
# The closed-loop check of int8dyn with self-attention as QAttention (the fastest 8-bit form of
# five-skill in bench/results/inference_int8dyn_paper_sizes.json) on the shipped go1_walk weights:
# checkpoints/go1_walk.onnx quantized by trainer.onnx_quantize.quantize_dynamic_int8(attention=True),
# its metadata kept (weights: int8dyn), then the paper suite on eval seeds 0 and 1. Not an export
# form: `export --weights int8dyn` writes the per-channel form without QAttention.
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
r=results/eval
tmp=$(mktemp -d)
.venv/bin/python - "$tmp/go1_walk_int8dyn_qattention.onnx" <<'PY'
import json
import sys

import onnx

from protocol.spaces import ONNX_METADATA_KEY
from trainer.onnx_quantize import quantize_dynamic_int8

src = onnx.load("checkpoints/go1_walk.onnx")
meta = json.loads({p.key: p.value for p in src.metadata_props}[ONNX_METADATA_KEY])
model = quantize_dynamic_int8(src, attention=True)
del model.metadata_props[:]
onnx.helper.set_model_props(model, {ONNX_METADATA_KEY: json.dumps({**meta, "weights": "int8dyn"})})
onnx.save(model, sys.argv[1])
PY
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy checkpoint:$tmp/go1_walk_int8dyn_qattention.onnx --suite paper \
      --trials 10 --seed $s --json $r/go1_walk_int8dyn_qattention_seed$s.json > $r/go1_walk_int8dyn_qattention_seed$s.md
done
