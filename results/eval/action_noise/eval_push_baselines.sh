cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
for s in 0 1; do
  .venv/bin/diffuseloco eval --policy checkpoint:runs/go1_walk_3m/go1_walk_3m.onnx --suite paper --trials 10 --seed $s --push --json results/eval/action_noise/walk_v5_3m_push_seed$s.json > results/eval/action_noise/walk_v5_3m_push_seed$s.md
done
