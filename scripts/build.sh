#!/usr/bin/env bash
# Configures and builds NFDT into build/ with all cores (ccache when present).
# Used by scripts/test.sh and scripts/demo.sh; safe to run repeatedly.
set -euo pipefail
cd "$(dirname "$0")/.."
# ccache keys on paths relative to the checkout, so clones at other paths
# (CI's fresh clone) reuse each other's objects.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
build_dir="${NFDT_BUILD_DIR:-build}"
if [[ ! -f "$build_dir/build.ninja" ]]; then
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$build_dir" -j"$(nproc)"
