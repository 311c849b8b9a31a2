#!/bin/bash
# bench/fuzz/run_fuzzers.sh [SECONDS] [BUILD_DIR] [TARGET...]: builds the
# libFuzzer targets of fuzz/ with clang, AddressSanitizer and
# UndefinedBehaviorSanitizer into BUILD_DIR (default build-fuzz), runs each
# for SECONDS (default 60) from a copy of its seed corpus and prints, per
# target: runs, runs per second, edges covered, corpus size, crashes
# (inputs saved under BUILD_DIR/crashes/<target>/) and slow units (inputs
# over 10 s, not errors). Exits 1 when a target crashed in this run (so
# scripts/sanitize.sh fuzz can run it in CI), 0 otherwise. Single
# allocations over 1 GiB count as crashes (-malloc_limit_mb), which is how an
# allocation bomb shows.
#   NFDT_FUZZ_OPT: the optimisation and debug flags (default "-O2 -g"; CI's
#   brief runs build with "-O1 -g1", about half the compile time).
set -u
seconds=${1:-60}
build=${2:-build-fuzz}
shift $(( $# < 2 ? $# : 2 ))
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(draco obj openmesh gltf pc2 model)
src=$(cd "$(dirname "$0")/../.." && pwd)
opt=${NFDT_FUZZ_OPT:--O2 -g}
flags="-fsanitize=address,undefined -fsanitize=fuzzer-no-link -fno-omit-frame-pointer"
[ "$seconds" -ge 1 ] 2>/dev/null || { echo "SECONDS must be >= 1"; exit 2; }
mkdir -p "$build"
if [ ! -f "$build/build.ninja" ]; then
  CCACHE_BASEDIR=$src cmake -S "$src" -B "$build" -G Ninja \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang \
    -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_CXX_FLAGS="$flags" \
    -DCMAKE_C_FLAGS="$flags" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$opt -DNDEBUG" \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="$opt -DNDEBUG" -DNFDT_FUZZ=ON -DNFDT_BUILD_TESTS=OFF \
    -DNFDT_BUILD_SERVICE=OFF >"$build/configure.log" 2>&1 ||
    { echo "configure failed, see $build/configure.log"; exit 1; }
fi
CCACHE_BASEDIR=$src nice cmake --build "$build" -j2 \
  --target "${targets[@]/#/nfdt_fuzz_}" >"$build/build.log" 2>&1 ||
  { echo "build failed, see $build/build.log"; exit 1; }
printf "%-9s %9s %9s %7s %7s %8s %5s\n" target runs "runs/s" edges corpus crashes slow
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  crashes="$build/crashes/$t"
  mkdir -p "$corpus" "$crashes"
  cp -n "$src/fuzz/corpus/$t/"* "$corpus/" 2>/dev/null
  [ -d "$src/fuzz/regressions/$t" ] && cp -n "$src/fuzz/regressions/$t/"* \
    "$corpus/" 2>/dev/null
  before=$(ls "$crashes" | grep -vc '^slow-unit-')
  log="$build/fuzz_$t.log"
  ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 \
    UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$build/fuzz/nfdt_fuzz_$t" "$corpus" -max_total_time="$seconds" \
    -malloc_limit_mb=1024 -rss_limit_mb=2048 -timeout=10 -max_len=65536 \
    -fork=1 -ignore_crashes=1 -artifact_prefix="$crashes/" >"$log" 2>&1
  runs=$(grep -o "^#[0-9]*" "$log" | tail -1 | tr -d '#')
  runs=${runs:-0}
  edges=$(grep -o "cov: [0-9]*" "$log" | tail -1 | awk '{print $2}')
  # crash-, oom-, timeout- and leak- files are crashes; slow-unit- files
  # (an input over 10 s, not an error) are counted apart.
  printf "%-9s %9s %9s %7s %7s %8s %5s\n" "$t" "$runs" \
    "$(( runs / (seconds > 0 ? seconds : 1) ))" "${edges:-?}" \
    "$(ls "$corpus" | wc -l)" "$(ls "$crashes" | grep -vc '^slow-unit-')" \
    "$(ls "$crashes" | grep -c '^slow-unit-')"
  after=$(ls "$crashes" | grep -vc '^slow-unit-')
  if [ "$after" -gt "$before" ]; then
    crashed=1
    echo "  $t: $((after - before)) new crash input(s) in $crashes; the log is $log"
  fi
done
exit "${crashed:-0}"
