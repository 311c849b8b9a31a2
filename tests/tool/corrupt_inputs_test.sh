#!/bin/bash
# nfdt mesh info on the readers' regression inputs (fuzz/regressions: files
# that crashed, hung or exhausted memory before, or declare counts over the
# read limits): each must fail cleanly, exit 1 with an "error: <path>:" line,
# not crash or hang. A few seeds (fuzz/corpus: valid small files) must read,
# exit 0, so the test sees the readers work at all.
#   corrupt_inputs_test.sh NFDT_BINARY FUZZ_DIR
set -u
nfdt=$1
fuzz=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
checked=0

# as_file TARGET INPUT: the input as a file `nfdt mesh info` reads (by
# extension); targets reading several formats start with a selector byte.
as_file() {
  local target=$1 input=$2 name ext selector
  name=$(basename "$input")
  name=${name%.*}
  case $target in
    draco) cp "$input" "$work/$name.drc"; echo "$work/$name.drc" ;;
    obj) cp "$input" "$work/$name.obj"; echo "$work/$name.obj" ;;
    gltf | openmesh)
      selector=$(od -An -tu1 -N1 "$input" | tr -d ' ')
      if [ "$target" = gltf ]; then
        ext=$([ $((selector % 2)) -eq 0 ] && echo glb || echo gltf)
      else
        ext=$(echo "ply off stl" | cut -d' ' -f$((selector % 3 + 1)))
      fi
      tail -c +2 "$input" >"$work/$name.$ext"
      echo "$work/$name.$ext" ;;
  esac
}

# expect CODE FILE: nfdt mesh info FILE exits CODE (1: with "error: FILE").
expect() {
  local code=$1 file=$2
  timeout 60 "$nfdt" mesh info "$file" >"$work/out" 2>"$work/err"
  local got=$?
  checked=$((checked + 1))
  if [ "$got" -ne "$code" ] ||
    { [ "$code" -eq 1 ] && ! grep -q -F -- "error: $file" "$work/err"; }; then
    echo "FAIL: nfdt mesh info $file exited $got (want $code), stderr:" >&2
    head -c 2000 "$work/err" >&2
    failures=$((failures + 1))
  fi
}

# One regression per reader path (fuzz_replay_* runs every one in-process;
# each run of nfdt loads LibTorch, so this list stays short).
for input in draco/cloud_declares_2147483647_points.drc \
  draco/edgebreaker_declares_1e9_faces.drc \
  draco/normalized_flag_byte_not_a_bool.drc \
  gltf/accessor_declares_2pow40_zeros.gltf \
  openmesh/ply_declares_2e9_vertices.ply openmesh/ply_header_openmesh_segv.ply \
  openmesh/off_declares_1.5e9_vertices.off \
  openmesh/off_keyword_suffix_openmesh_reserve.off; do
  [ -f "$fuzz/regressions/$input" ] ||
    { echo "FAIL: $input missing" >&2; failures=$((failures + 1)); continue; }
  expect 1 "$(as_file "${input%%/*}" "$fuzz/regressions/$input")"
done
# Valid files of each reader.
for seed in draco/edgebreaker.drc obj/cube.obj gltf/rig.glb \
  openmesh/cube.ply; do
  expect 0 "$(as_file "${seed%%/*}" "$fuzz/corpus/$seed")"
done

[ "$checked" -gt 0 ] || { echo "FAIL: no inputs under $fuzz" >&2; exit 1; }
[ "$failures" -eq 0 ] &&
  echo "nfdt mesh info: $checked inputs, regressions refused, seeds read"
exit "$failures"
