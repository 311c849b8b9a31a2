#!/usr/bin/env bash
# Builds the libraries that parse untrusted input (core/base, geometry, io,
# synth, datagen, render and the fuzz targets' replay of their corpora) with
# AddressSanitizer and UndefinedBehaviorSanitizer into build-asan/ and runs
# their tests. The network (LibTorch), the trainer, the tool and the service
# are left out: LibTorch itself is not instrumented and its tests double the
# time; the decoders they call are covered here and by the fuzzers
# (fuzz/README.md). Called by scripts/test.sh; safe to run repeatedly.
set -euo pipefail
cd "$(dirname "$0")/.."
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
# Debug info would put the checkout's path into ccache's key: clones at other
# paths (CI's fresh clone) share objects without it.
export CCACHE_NOHASHDIR=1
build_dir="${NFDT_ASAN_BUILD_DIR:-build-asan}"
flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
if [[ ! -f "$build_dir/build.ninja" ]]; then
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_C_FLAGS="$flags" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
fi
targets=(nfdt_base_test nfdt_geometry_test nfdt_io_test nfdt_synth_test
         nfdt_datagen_test nfdt_render_test)
for t in draco obj openmesh gltf pc2; do targets+=("nfdt_fuzz_$t"); done
cmake --build "$build_dir" -j"$(nproc)" --target "${targets[@]}"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
# HostMemoryTest tunes glibc's malloc, which the sanitizers replace.
ctest --test-dir "$build_dir" -j"$(nproc)" --output-on-failure \
  -L '^(base|geometry|io|synth|datagen|render|fuzz)$' -E '^HostMemoryTest\.'
