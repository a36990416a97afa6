#!/usr/bin/env bash
# The whole test suite: install, configure, build everything, ctest. `.ci/run`
# calls this. Arguments go to ctest (e.g. scripts/test.sh -R layering).
# A skipped test fails the run unless it is listed, with its reason, in
# tests/allowed_skips.txt (ctest counts skips as passes; we do not).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
scripts/setup.sh all
cd "$BUILD_DIR"
start=$SECONDS
echo "test: running ctest with ${CTEST_JOBS:-2} jobs"
status=0
ctest --output-on-failure --timeout 600 -j "${CTEST_JOBS:-2}" --output-junit ctest-results.xml "$@" || status=$?
echo "test: ctest took $((SECONDS - start)) s"
python3 ../scripts/check_skips.py ctest-results.xml ../tests/allowed_skips.txt || status=1
exit $status
