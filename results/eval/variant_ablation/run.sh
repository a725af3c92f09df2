#!/usr/bin/env bash
# Which difference of sim/assets/go1_variant_damped_soft.xml makes the shipped policies over-turn:
# one Go1 description per difference (derived from sim/assets/go1.xml with sed, written to
# $TMPDIR), each evaluated on the two turn goals, 10 trials, eval seed 0. Args: checkpoint names.
# VARIANTS: which descriptions (default the variant's three differences); soft_hip_damping and
# soft_all_damping add the hip, or every leg joint's, damping at 2x nominal to the soft contacts
# (the data's randomized damping averages 2x), testing turn_regression.py's account.
set -euo pipefail
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=1
out=results/eval/variant_ablation
tmp=$(mktemp -d)
base=sim/assets/go1.xml
sed 's/damping="0.6"/damping="2.0"/' $base > $tmp/damping.xml
sed 's/priority="1" condim="6"/priority="1" condim="6" solref="0.07 1"/' $base > $tmp/soft_contacts.xml
sed -e 's/integrator="implicitfast"/integrator="RK4"/' \
    -e 's/contype="1" conaffinity="0" friction/contype="1" conaffinity="1" friction/' $base > $tmp/rk4_selfcollision.xml
sed -e 's/priority="1" condim="6"/priority="1" condim="6" solref="0.07 1"/' \
    -e 's/damping="1" range/damping="2" range/' $base > $tmp/soft_hip_damping.xml
sed -e 's/priority="1" condim="6"/priority="1" condim="6" solref="0.07 1"/' \
    -e 's/damping="1" range/damping="2" range/' -e 's/damping="0.6"/damping="1.2"/' $base > $tmp/soft_all_damping.xml
for f in $tmp/*.xml; do cmp -s $f $base && { echo "sed changed nothing in $f"; exit 1; }; done
for name in ${@:-go1_multiskill go1_walk}; do
  for variant in ${VARIANTS:-damping soft_contacts rk4_selfcollision}; do
    for turn in left:0.3,0.3,0.27 right:0.3,-0.3,0.27; do
      goal=${turn#*:}
      tag=${name}_${variant}_turn_${turn%%:*}
      .venv/bin/diffuseloco eval --policy checkpoint:checkpoints/$name.onnx --goal $goal --trials 10 \
          --seed 0 --model $tmp/$variant.xml --json $out/$tag.json > $out/$tag.md
    done
  done
done
