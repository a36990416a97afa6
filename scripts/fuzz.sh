#!/usr/bin/env bash
# libFuzzer runs of the parser harnesses (tests/fuzz/, docs/testing.md "Fuzzing").
#   scripts/fuzz.sh [RUNS] [HARNESS...]   default: 1000000 runs of each harness
#   MAX_TIME=10 scripts/fuzz.sh -1 ...    10 s each (RUNS -1: no run limit)
#   FUZZ_SEED=1 scripts/fuzz.sh ...       libFuzzer's -seed (default: a random one per run)
# Configures and builds build-fuzz/ (clang-14, -DVIEWSPHERE_FUZZ=ON: ASan +
# UBSan + coverage) with only the harness targets, niced. Each harness grows
# its corpus in build-fuzz/corpus/NAME from the seeds and regressions of
# fixtures/fuzz/NAME; a finding is written to build-fuzz/artifacts/NAME/ (copy
# it to fixtures/fuzz/NAME/regressions/ once it is fixed). Prints per harness
# runs, seconds, findings and corpus size; exits 1 on any crash, timeout, leak
# or out-of-memory.
set -euo pipefail
cd "$(dirname "$0")/.."
all=(exif image_header session_json journal edits colmap_model ply)
runs=${1:-1000000}
shift || true
harnesses=("$@")
[ ${#harnesses[@]} -gt 0 ] || harnesses=("${all[@]}")
BUILD_DIR=${FUZZ_BUILD_DIR:-build-fuzz}

max_len() {
  case "$1" in
    exif | image_header) echo 16384 ;;  # the seed JPEGs are < 7 KB
    session_json | journal) echo 8192 ;;
    *) echo 4096 ;;
  esac
}

for h in "${harnesses[@]}"; do
  [[ " ${all[*]} " == *" $h "* ]] || { echo "fuzz: unknown harness '$h' (one of: ${all[*]})" >&2; exit 2; }
done
command -v clang++-14 >/dev/null || { echo "fuzz: clang++-14 missing: apt-get install clang-14 libclang-rt-14-dev" >&2; exit 1; }

start=$SECONDS
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  echo "fuzz: configuring $BUILD_DIR"
  generator=()
  command -v ninja >/dev/null && generator=(-G Ninja)
  CC=clang-14 CXX=clang++-14 cmake -S . -B "$BUILD_DIR" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DVIEWSPHERE_FUZZ=ON -DVIEWSPHERE_BUILD_TESTS=OFF -DVIEWSPHERE_BUILD_BENCH=OFF ${CMAKE_ARGS:-}
fi
targets=()
for h in "${harnesses[@]}"; do targets+=("${h}_fuzz"); done
echo "fuzz: building ${targets[*]} in $BUILD_DIR"
nice -n 10 cmake --build "$BUILD_DIR" -j "${JOBS:-2}" --target "${targets[@]}"
echo "fuzz: build took $((SECONDS - start)) s"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:abort_on_error=1:print_stacktrace=1}
findings=0
printf '%-14s %10s %8s %8s %7s %7s %7s %8s\n' harness runs seconds exec/s crashes timeouts leaks corpus
for h in "${harnesses[@]}"; do
  corpus="$BUILD_DIR/corpus/$h"
  artifacts="$BUILD_DIR/artifacts/$h"
  log="$BUILD_DIR/fuzz-$h.log"
  mkdir -p "$corpus" "$artifacts"
  before=$(find "$artifacts" -type f | wc -l)
  touch "$log.start"
  args=(-runs="$runs" -max_len="$(max_len "$h")" -timeout=10 -rss_limit_mb=2048 -detect_leaks=1
        -print_final_stats=1 -artifact_prefix="$artifacts/")
  [ -z "${MAX_TIME:-}" ] || args+=(-max_total_time="$MAX_TIME")
  [ -z "${FUZZ_SEED:-}" ] || args+=(-seed="$FUZZ_SEED")
  t0=$SECONDS
  rc=0
  nice -n 10 "$BUILD_DIR/tests/fuzz/${h}_fuzz" "${args[@]}" "$corpus" "fixtures/fuzz/$h" >"$log" 2>&1 || rc=$?
  seconds=$((SECONDS - t0))
  executed=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  crashes=$(find "$artifacts" -type f \( -name 'crash-*' -o -name 'oom-*' -o -name 'deadly-*' \) -newer "$log.start" 2>/dev/null | wc -l)
  timeouts=$(find "$artifacts" -type f -name 'timeout-*' -newer "$log.start" 2>/dev/null | wc -l)
  leaks=$(find "$artifacts" -type f -name 'leak-*' -newer "$log.start" 2>/dev/null | wc -l)
  after=$(find "$artifacts" -type f | wc -l)
  [ "$after" -gt "$before" ] || [ "$rc" -eq 0 ] || crashes=$((crashes + 1))  # died without an artifact
  printf '%-14s %10s %8s %8s %7s %7s %7s %8s\n' "$h" "${executed:-?}" "$seconds" "${rate:-?}" \
    "$crashes" "$timeouts" "$leaks" "$(find "$corpus" -type f | wc -l)"
  if [ "$rc" -ne 0 ] || [ $((crashes + timeouts + leaks)) -gt 0 ]; then
    findings=$((findings + 1))
    echo "fuzz: $h found something (exit $rc): see $log and $artifacts/" >&2
    grep -m3 -E 'ERROR: |runtime error|Check failed|VS_CHECK' "$log" >&2 || true
  fi
done
[ "$findings" -eq 0 ] || { echo "fuzz: $findings harness(es) with findings" >&2; exit 1; }
echo "fuzz: no crash, timeout or leak in ${#harnesses[@]} harness(es)"
