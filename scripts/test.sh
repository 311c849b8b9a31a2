#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds everything and runs the whole
# test suite (unit and integration tests, real server on loopback), then
# the input-parsing libraries' tests under ASan and UBSan (scripts/sanitize.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/install-deps.sh
scripts/build.sh
ctest --test-dir "${NFDT_BUILD_DIR:-build}" -j"$(nproc)" --output-on-failure
# The input-parsing libraries again under AddressSanitizer and UBSan.
scripts/sanitize.sh
