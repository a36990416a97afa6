#!/usr/bin/env bash
# The whole test suite: install, configure, build everything, ctest, and a
# short libFuzzer run of every parser harness. `.ci/run` calls this.
# Arguments go to ctest (e.g. scripts/test.sh -R layering); with arguments, or
# with FUZZ_SECONDS=0, the fuzz run is left out.
# A skipped test fails the run unless it is listed, with its reason, in
# tests/allowed_skips.txt (ctest counts skips as passes; we do not).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
FUZZ_SECONDS=${FUZZ_SECONDS:-10}
[ $# -eq 0 ] || FUZZ_SECONDS=0
scripts/setup.sh all
status=0
fuzz_status="left out (FUZZ_SECONDS=0 or ctest arguments given)"
if [ "$FUZZ_SECONDS" -gt 0 ]; then
  # A clang build of the harnesses in build-fuzz/ (scripts/fuzz.sh), then each
  # harness for FUZZ_SECONDS from its seed corpus, with a fixed libFuzzer seed
  # (FUZZ_SEED, default 1) so that a run explores the same inputs each time.
  # A failing build or any finding fails the run.
  echo "test: fuzzing each parser harness for $FUZZ_SECONDS s (seed ${FUZZ_SEED:-1})"
  if FUZZ_SEED=${FUZZ_SEED:-1} MAX_TIME=$FUZZ_SECONDS scripts/fuzz.sh -1; then
    fuzz_status="passed ($FUZZ_SECONDS s per harness)"
  else
    fuzz_status="FAILED (see the fuzz table above)"
    status=1
  fi
fi
cd "$BUILD_DIR"
start=$SECONDS
echo "test: running ctest with ${CTEST_JOBS:-2} jobs"
ctest --output-on-failure --timeout 600 -j "${CTEST_JOBS:-2}" --output-junit ctest-results.xml "$@" || status=1
echo "test: ctest took $((SECONDS - start)) s"
python3 ../scripts/check_skips.py ctest-results.xml ../tests/allowed_skips.txt || status=1
echo "test: short fuzz run: $fuzz_status"
exit $status
