#!/bin/bash
# The nfdt tool's exit codes, what a farm job or a script branches on:
# 0 done, 1 failed (a file, the data), 2 bad flags (a flag's name or value,
# including option values the command's own validation refuses), each with
# an "error:" line that names what is wrong.
#   exit_codes_test.sh NFDT_BINARY
set -u
nfdt=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0

# expect CODE PATTERN ARGS...: nfdt ARGS exits CODE with PATTERN on stderr.
expect() {
  local code=$1 pattern=$2
  shift 2
  "$nfdt" "$@" >"$work/out" 2>"$work/err"
  local got=$?
  if [ "$got" -ne "$code" ] || ! grep -q -- "$pattern" "$work/err"; then
    echo "FAIL: nfdt $* exited $got (want $code), stderr:" >&2
    cat "$work/err" >&2
    failures=$((failures + 1))
  fi
}

expect 2 "unknown command" no-such-command
expect 2 "error: .*--no-such-flag" train --no-such-flag
expect 2 "batch_size must be >= 1 (see nfdt train --help)" \
  train --dataset "$work/none" --out "$work/m.nfdt" --batch 0
expect 2 "num_patches must be >= 1.*(see nfdt datagen --help)" \
  datagen --template "$work/rig" --database "$work/db" --out "$work/ds" \
  --patches 0
expect 2 "--split: 'train' or 'heldout'" \
  datagen --template "$work/rig" --database "$work/db" --out "$work/ds" \
  --split both
expect 2 'error: --units: "arkit52" is not core or arkit' \
  synth --out "$work/w" --units arkit52
# Valid flags, missing data: a failure, not a usage error.
expect 1 "$work/rig" \
  datagen --template "$work/rig" --database "$work/db" --out "$work/ds"
expect 1 "$work/none" \
  train --dataset "$work/none" --out "$work/m.nfdt" --quiet
# Shapes side by side: one PNG with a titled panel per mesh; a title per
# mesh or none.
printf 'v 0 0 0\nv 10 0 0\nv 0 10 0\nv 10 10 2\nf 1 2 4 3\n' >"$work/a.obj"
printf 'v 0 0 1\nv 10 0 0\nv 0 10 0\nv 10 10 4\nf 1 2 4 3\n' >"$work/b.obj"
for args in "--mesh $work/a.obj --out $work/one.png" \
  "--mesh $work/a.obj,$work/b.obj --titles kit,nfdt --out $work/two.png"; do
  # shellcheck disable=SC2086  # the words are the flags
  if ! "$nfdt" render $args --width 64 --height 64 >/dev/null 2>"$work/err"; then
    echo "FAIL: nfdt render $args: $(cat "$work/err")" >&2
    failures=$((failures + 1))
  fi
done
one=$(od -An -tu1 -j16 -N4 "$work/one.png" | awk '{print $1*16777216+$2*65536+$3*256+$4}')
two=$(od -An -tu1 -j16 -N4 "$work/two.png" | awk '{print $1*16777216+$2*65536+$3*256+$4}')
if [ "$one" != 64 ] || [ "$two" -le 128 ]; then
  echo "FAIL: render widths $one (want 64) and $two (want > 128)" >&2
  failures=$((failures + 1))
fi
expect 2 "--titles: 1 titles for 2 meshes" \
  render --mesh "$work/a.obj,$work/b.obj" --titles "kit" \
  --out "$work/bad.png"
expect 1 "$work/none.obj" \
  render --mesh "$work/a.obj,$work/none.obj" --out "$work/bad.png"

[ "$failures" -eq 0 ] && echo "nfdt exit codes: all as documented"
exit "$failures"
