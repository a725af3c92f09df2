# Sourced by walk_580.sh and multiskill_instride.sh: evaluations that two copies of one script share
# on two cores. Each is skipped when its JSON exists or when the other copy holds its OUT.lock folder
# (an interrupted copy leaves one: delete it). Needs $r (results folder), $dl (the CLI), $onnx.
claim() {  # OUT_STEM: true when this copy should produce OUT_STEM.json
  [ ! -f $r/$1.json ] && mkdir $r/$1.lock 2>/dev/null
}
evaluate() {  # OUT_STEM ARGS...: diffuseloco eval of $onnx into OUT_STEM.json and .md
  local out=$1; shift
  if claim $out; then
    $dl eval --policy checkpoint:$onnx "$@" --json $r/$out.json > $r/$out.md
    rmdir $r/$out.lock
  fi
}
