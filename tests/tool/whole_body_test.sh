#!/bin/bash
# A character delivered as a whole body (issue 28): the MakeHuman character
# of ../shared/data (decimetres, +y up, facing +z) given the default model's
# rig with units detected and with --target-units dm, and a sequence with
# `nfdt transfer`. The head is found on the body ("whole body" in the
# registration line), jawOpen parts the lips by at least 0.7 of the
# template's opening (the shape checks' bar), and every output keeps the
# body's vertex count, order and units: the vertices below the head region
# are the neutral's to the byte in every shape and frame. Skipped (77)
# without the shared data.
#   whole_body_test.sh NFDT_BINARY MODEL SHARED_DATA_DIR
set -u
nfdt=$1
model=$2
body=${NFDT_SHARED_DATA_DIR:-$3}/makehuman/makehuman_character.obj
if [ ! -f "$body" ]; then
  echo "skipped: no $body (set NFDT_SHARED_DATA_DIR)"
  exit 77
fi
. "$(dirname "$0")/test_lib.sh"

# still OUT_DIR CUT: every mesh in OUT_DIR has the neutral's vertex lines
# (neutral.obj there, else the input) wherever the neutral's y is below CUT.
still() {
  local dir=$1 cut=$2 neutral=$1/neutral.obj
  [ -f "$neutral" ] || neutral=$body
  local count=0
  for mesh in "$dir"/*.obj; do
    [ "$mesh" = "$dir/neutral.obj" ] && continue
    count=$((count + 1))
    local moved
    moved=$(paste -d'|' <(grep '^v ' "$neutral") <(grep '^v ' "$mesh") |
      awk -F'|' -v cut="$cut" '{split($1, a, " "); split($2, b, " ")
        if (a[3] + 0 < cut + 0 && (a[2] + 0 != b[2] + 0 || a[3] + 0 != b[3] + 0 ||
            a[4] + 0 != b[4] + 0)) n++}
        END {print n + 0}')
    [ "$moved" -eq 0 ] || fail "$mesh moves $moved vertices below y = $cut"
    [ "$(grep -c '^v ' "$mesh")" -eq 13886 ] ||
      fail "$mesh does not have the body's 13886 vertices"
  done
  [ "$count" -gt 0 ] || fail "no meshes in $dir"
}

# check_log LOG WHAT: the head found, read in decimetres, the lips part;
# sets $cut to the head region's lower edge (dm).
check_log() {
  local log=$1 what=$2
  cat "$log"
  grep -q "head: whole body, up +y (.*), front +z (.*); neck at" "$log" ||
    fail "($what) the registration line does not say the head was found"
  grep -q "alignment: units dm" "$log" || fail "($what) not read in decimetres"
  cut=$(sed -n 's/.*region above \([0-9.]*\) dm.*/\1/p' "$log")
  [ -n "$cut" ] || fail "($what) no head region in the registration line"
  local lips
  lips=$(sed -n 's/^  jawOpen: lips [0-9.]* of [0-9.]* mm (\([0-9.]*\)).*/\1/p' "$log")
  awk -v r="${lips:-0}" 'BEGIN {exit !(r >= 0.7)}' ||
    fail "($what) jawOpen parts the lips by ${lips:-nothing} of the template's"
}

# Units detected, an OBJ folder; units given, a GLB with morph targets.
"$nfdt" transfer-rig --model "$model" --target "$body" --out "$work/rig" \
  >"$work/log" 2>&1 || fail "transfer-rig: $(cat "$work/log")"
check_log "$work/log" "auto units"
[ -n "$cut" ] && still "$work/rig" "$cut"
"$nfdt" transfer-rig --model "$model" --target "$body" --target-units dm \
  --out "$work/rig.glb" >"$work/log" 2>&1 ||
  fail "transfer-rig --target-units dm: $(cat "$work/log")"
check_log "$work/log" "--target-units dm"
"$nfdt" mesh info "$work/rig.glb" --shapes >"$work/info" 2>&1 ||
  fail "mesh info of the GLB: $(cat "$work/info")"
grep -q "vertices *13886" "$work/info" || fail "the GLB is not the whole body"
grep -q "jawOpen" "$work/info" || fail "the GLB lacks jawOpen"
grep -q "min (-4.9627, -8.1676, -1.0154)" "$work/info" ||
  fail "the GLB's neutral is not the body in its own decimetres"

# A sequence: the model's rig as frames.
"$nfdt" synth --out "$work/w" --seed 1 --subjects 1 --heldout 0 \
  --expressions 1 --sequences 0 --eval-subjects 0 >/dev/null 2>&1 ||
  fail "synth --seed 1"
"$nfdt" transfer --model "$model" --target "$body" \
  --frames "$work/w/template/rig.glb" --out "$work/seq" >"$work/log_seq" 2>&1 ||
  fail "transfer of a sequence: $(cat "$work/log_seq")"
cut=$(sed -n 's/.*region above \([0-9.]*\) dm.*/\1/p' "$work/log_seq")
[ -n "$cut" ] && still "$work/seq" "$cut"

[ "$failures" -eq 0 ] && echo "whole body: head found, lips part, body still"
exit "$failures"
