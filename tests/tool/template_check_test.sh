#!/bin/bash
# A model refuses frames authored against a template other than its own
# (exit 1, an error naming both and the distance) unless --map-template; a
# test world (nfdt synth --test-world K) keeps the training world's template.
#   template_check_test.sh NFDT_BINARY MODEL
set -u
nfdt=$1
model=$2
. "$(dirname "$0")/test_lib.sh"

# Two small worlds: seed 4242's template lies about 1 mm from the model's;
# test world 1 of seed 1 is the model's template with new people.
"$nfdt" synth --out "$work/w4242" --seed 4242 --subjects 6 --heldout 1 \
  --expressions 2 --sequences 0 --eval-subjects 1 >/dev/null 2>&1 ||
  fail "synth --seed 4242"
"$nfdt" synth --out "$work/t1" --test-world 1 --subjects 1 --expressions 2 \
  --sequences 0 >/dev/null 2>&1 || fail "synth --test-world 1"

"$nfdt" eval --world "$work/w4242" --model "$model" --method delta,nfdt \
  --out "$work/e" >"$work/out" 2>"$work/err"
code=$?
if [ "$code" -ne 1 ] ||
  ! grep -q "w4242/template/rig.glb: template neutral differs from the template .*default.nfdt was trained for by up to [0-9.]* mm" "$work/err"; then
  fail "eval on another template exited $code: $(cat "$work/err")"
fi
"$nfdt" render --world "$work/w4242" --case subject_005_static --frames 0 \
  --model "$model" --method nfdt --out "$work/r" >"$work/out" 2>"$work/err"
code=$?
if [ "$code" -ne 1 ] || ! grep -q "template neutral differs" "$work/err"; then
  fail "render on another template exited $code: $(cat "$work/err")"
fi
"$nfdt" transfer-rig --model "$model" --rig "$work/w4242/template/rig.glb" \
  --target "$work/w4242/eval/subject_005_static/target_neutral.obj" \
  --keep-pose --out "$work/rig.glb" >"$work/out" 2>"$work/err"
code=$?
if [ "$code" -ne 1 ] || ! grep -q "template neutral differs" "$work/err"; then
  fail "transfer-rig --rig of another template exited $code: $(cat "$work/err")"
fi
# Mapped, the same evaluation runs.
"$nfdt" eval --world "$work/w4242" --model "$model" --method prior \
  --map-template --subjects 0 --out "$work/e" >"$work/out" 2>"$work/err" ||
  fail "eval --map-template: $(cat "$work/err")"
# The test world's template is the model's: no flag needed.
"$nfdt" eval --world "$work/t1" --model "$model" --method delta,prior \
  --subjects 0 --out "$work/t" >"$work/out" 2>"$work/err" ||
  fail "eval on test world 1: $(cat "$work/err")"
grep -q '"test_world": 1' "$work/t1/manifest.json" ||
  fail "test world manifest lacks test_world"
if grep -q '"split": "train"' "$work/t1/manifest.json"; then
  fail "test world has training subjects"
fi

[ "$failures" -eq 0 ] && echo "template checks: all as documented"
exit "$failures"
