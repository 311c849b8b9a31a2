#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine, builds everything and runs the whole
# test suite (unit and integration tests, real server on loopback), then the
# unit and service tests under ASan + UBSan, the service tests under TSan
# and each fuzz target briefly (scripts/sanitize.sh says what is left out
# and why).
set -euo pipefail
cd "$(dirname "$0")/.."
deploy/install-deps.sh
scripts/build.sh
ctest --test-dir "${NFDT_BUILD_DIR:-build}" -j"$(nproc)" --output-on-failure
# Again under AddressSanitizer + UBSan (build-asan/) and ThreadSanitizer
# (build-tsan/); then libFuzzer (build-fuzz/).
scripts/sanitize.sh
