#!/usr/bin/env bash
# The whole test suite: install, configure, build, ctest. `.ci/run` calls this.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
scripts/setup.sh
cd "$BUILD_DIR"
ctest --output-on-failure --timeout 600 -j "${CTEST_JOBS:-2}" "$@"
