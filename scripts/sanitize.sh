#!/usr/bin/env bash
# Sanitizer runs (nightly-style: each is a full build of its own).
#   scripts/sanitize.sh asan [ctest args]   ASan + UBSan build in build-asan/, the whole suite
#   scripts/sanitize.sh tsan [ctest args]   TSan build in build-tsan/, the threaded capture tests
# Any sanitizer report fails the test that produced it (halt_on_error), so
# ctest's summary is the report count: 0 failed = 0 reports.
set -euo pipefail
cd "$(dirname "$0")/.."
kind=${1:-asan}
shift || true
case "$kind" in
  asan)
    export BUILD_DIR=build-asan
    # -O3 with line tables only (-g1): stack traces keep file:line, and the
    # build takes far less than -O2 -g on Eigen, Ceres and Open3D code.
    export CXXFLAGS="${CXXFLAGS:--g1}"
    export CMAKE_ARGS="-DVIEWSPHERE_SANITIZE=ON -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-}"
    scripts/setup.sh all
    export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:abort_on_error=0:detect_stack_use_after_return=1
    export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
    export LSAN_OPTIONS=suppressions=$PWD/tests/sanitizers/lsan.supp
    cd "$BUILD_DIR"
    ctest --output-on-failure --timeout 1800 -j "${CTEST_JOBS:-2}" "$@"
    ;;
  tsan)
    export BUILD_DIR=build-tsan
    export CMAKE_ARGS="-DVIEWSPHERE_TSAN=ON ${CMAKE_ARGS:-}"
    scripts/setup.sh viewsphere loop_e2e_test capture_loop_test live_localizer_test session_recorder_test
    export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/sanitizers/tsan.supp"
    cd "$BUILD_DIR"
    ctest --output-on-failure --timeout 1800 -j 1 -R "${TSAN_TESTS:-LoopE2eTest.CaptureShowsHintsAndCoverageAndKeepsItsShots|CaptureLoop|LiveLocalizer|SessionRecorder}" "$@"
    ;;
  *)
    echo "sanitize: unknown kind '$kind' (asan or tsan)" >&2
    exit 2
    ;;
esac
