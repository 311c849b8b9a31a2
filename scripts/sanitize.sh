#!/usr/bin/env bash
# scripts/sanitize.sh [address] [thread] [fuzz]: the tests again under
# sanitizers, each in its own build folder (all three when no argument is
# given). Called by scripts/test.sh after the suite; safe to run repeatedly.
#
#   address: AddressSanitizer + UndefinedBehaviorSanitizer in build-asan/:
#     the tests of base, geometry, io, synth, datagen, render, nn, trainer and
#     service (the real nfdt-server and nfdt-client, built the same way), and
#     the fuzz targets replaying their corpora and regressions with no single
#     allocation over 1 GiB allowed (as bench/fuzz/run_fuzzers.sh fuzzes).
#   thread: ThreadSanitizer in build-tsan/: the service tests (several
#     streams at once, drain, failover, metrics, on loopback).
#   fuzz: each libFuzzer target of fuzz/ for NFDT_FUZZ_SECONDS (default 10)
#     from its seed corpus and regressions, built with clang, ASan + UBSan
#     at -O1 -g1 in build-fuzz/ (bench/fuzz/run_fuzzers.sh); any crash,
#     out-of-memory or timeout input fails the run. A cold build of the six
#     targets took 113 s on the 2-core build machine (2026-12-22).
#
# Left out, for CI's time and because they measure rather than check:
#   DefaultModelTest.*, Bands/TinyFitTest.* (nn): the committed model's
#     accuracy and training to convergence, 9.4 minutes of test time at
#     release speed on the 2-core build machine; the engine and learner code
#     they run is in EngineTest and LearnerTest.
#   LargeTargetTest.* (service): latency (< 1 s) and resident-memory bounds
#     for a 40k-vertex target, which hold at release speed. Under ASan the
#     first frame took 1.6 s, and the stalled reader's stream did not end
#     within the test's 20 s window (the test then read on for over 15
#     minutes); resident memory counts ASan's shadow and quarantine too.
#   HostMemoryTest.* (base): tunes glibc's malloc, which they replace.
#
# LibTorch, gRPC, abseil and the other Debian libraries are not instrumented.
# For ASan that only means their own bugs go unseen; no suppression is
# needed (libstdc++ annotates containers only with _GLIBCXX_SANITIZE_VECTOR,
# so mixing in uninstrumented code gives no container-overflow reports, and
# LSan found no leaks). For TSan, synchronisation inside them is invisible:
# ignore_noninstrumented_modules=1 stops checking memcpy, malloc and the like
# called from them, and scripts/sanitizers/tsan.supp names the gRPC
# libraries whose races are not reported (it says why, and what that hides).
# The servers the tests start run one LibTorch thread (--threads 1).
# Reports of every process, the spawned servers and clients too, go to
# <build>/sanitizer-reports/ (UBSan's to stderr); any report fails the run.
#
# -O1 -g1 (line tables: file and line in reports) halves compile time
# against -O2 -g.
set -euo pipefail
cd "$(dirname "$0")/.."
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
# Debug info would put the checkout's path into ccache's key: clones at other
# paths (CI's fresh clone) share objects without it.
export CCACHE_NOHASHDIR=1

# configure_and_build DIR SANITIZERS TARGET...: (re)configures DIR for
# -fsanitize=SANITIZERS when they changed, then builds the targets.
configure_and_build() {
  local dir=$1 sanitizers=$2
  shift 2
  local flags="-fsanitize=$sanitizers -fno-sanitize-recover=all -fno-omit-frame-pointer"
  if [[ ! -f "$dir/build.ninja" || "$(cat "$dir/.sanitize-flags" 2>/dev/null)" != "$flags" ]]; then
    cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_C_FLAGS="$flags" \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
      -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
      -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=$sanitizers" >/dev/null
    echo "$flags" >"$dir/.sanitize-flags"
  fi
  cmake --build "$dir" -j"$(nproc)" --target "$@"
}

# run_tests DIR CTEST_ARGS...: runs ctest; fails on a failed test or on any
# sanitizer report left in DIR/sanitizer-reports.
run_tests() {
  local dir=$1 status=0
  shift
  ctest --test-dir "$dir" -j"$(nproc)" --output-on-failure "$@" || status=$?
  if compgen -G "$dir/sanitizer-reports/*" >/dev/null; then
    echo "sanitizer reports in $dir/sanitizer-reports:"
    cat "$dir"/sanitizer-reports/*
    status=1
  fi
  return "$status"
}

# reports_dir DIR: an empty DIR/sanitizer-reports, as an absolute path.
reports_dir() {
  rm -rf "$1/sanitizer-reports"
  mkdir -p "$1/sanitizer-reports"
  echo "$PWD/$1/sanitizer-reports"
}

address() {
  local dir="${NFDT_ASAN_BUILD_DIR:-build-asan}"
  local targets=(nfdt_base_test nfdt_geometry_test nfdt_io_test
                 nfdt_synth_test nfdt_datagen_test nfdt_render_test
                 nfdt_nn_test nfdt_trainer_test nfdt_service_test)
  for t in draco obj openmesh gltf pc2 model; do targets+=("nfdt_fuzz_$t"); done
  configure_and_build "$dir" address,undefined "${targets[@]}"
  local reports
  reports=$(reports_dir "$dir")
  local asan="detect_leaks=1:abort_on_error=1:strict_string_checks=1:log_path=$reports/asan"
  # UBSan ends the process at its first report (-fno-sanitize-recover);
  # gcc's runtime writes it to stderr whatever log_path says.
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
  ASAN_OPTIONS="$asan" run_tests "$dir" \
    -L '^(base|geometry|io|synth|datagen|render|nn|trainer|service)$' \
    -E '^(HostMemoryTest|DefaultModelTest|Bands/TinyFitTest|LargeTargetTest)\.'
  # The fuzz replays as libFuzzer's -malloc_limit_mb=1024 would run them:
  # an allocation bomb in fuzz/regressions fails here, not only in a fuzzer.
  ASAN_OPTIONS="$asan:max_allocation_size_mb=1024" run_tests "$dir" -L '^fuzz$'
}

thread() {
  local dir="${NFDT_TSAN_BUILD_DIR:-build-tsan}"
  configure_and_build "$dir" thread nfdt_service_test
  local reports
  reports=$(reports_dir "$dir")
  TSAN_OPTIONS="suppressions=$PWD/scripts/sanitizers/tsan.supp:ignore_noninstrumented_modules=1:log_path=$reports/tsan:second_deadlock_stack=1" \
    run_tests "$dir" -L '^service$' -E '^LargeTargetTest\.'
}

fuzz() {
  NFDT_FUZZ_OPT="-O1 -g1" bench/fuzz/run_fuzzers.sh \
    "${NFDT_FUZZ_SECONDS:-10}" "${NFDT_FUZZ_BUILD_DIR:-build-fuzz}"
}

modes=("$@")
[[ ${#modes[@]} -eq 0 ]] && modes=(address thread fuzz)
for mode in "${modes[@]}"; do
  case "$mode" in
    address | thread | fuzz) "$mode" ;;
    *) echo "usage: scripts/sanitize.sh [address] [thread] [fuzz]" >&2; exit 2 ;;
  esac
done
