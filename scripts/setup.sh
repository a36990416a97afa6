#!/usr/bin/env bash
# Installs every Debian package viewsphere needs (idempotent), configures and
# builds into build/. Run as root on Debian 12.
#   scripts/setup.sh                 install + configure + build what the demo needs (viewsphere)
#   scripts/setup.sh all             ... and every test and benchmark
#   scripts/setup.sh TARGET...       ... and these CMake targets
#   BUILD_DIR=out JOBS=1 scripts/setup.sh
# Each step prints what it does and how long it took.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(viewsphere)

step_start=0
step() { step_start=$SECONDS; echo "setup: $*"; }
done_step() { echo "setup:   done in $((SECONDS - step_start)) s"; }

step "checking the Debian packages of scripts/packages.txt"
mapfile -t packages < <(grep -vE '^\s*(#|$)' scripts/packages.txt)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# npm (the glTF validator the export tests run): Debian's nodejs has it as a
# package of its own, NodeSource's nodejs bundles it (and conflicts with it).
command -v npm >/dev/null 2>&1 || missing+=(npm)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${#missing[@]} Debian packages: ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: packages are missing and this is not root; run as root or install: ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all ${#packages[@]} Debian packages present"
fi
done_step

generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  step "configuring $BUILD_DIR (CMake, RelWithDebInfo)"
  cmake -S . -B "$BUILD_DIR" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo ${CMAKE_ARGS:-}
  done_step
fi
if [ "${targets[*]}" = all ]; then
  step "building every target in $BUILD_DIR with $JOBS jobs (the product, tests, benchmarks)"
  cmake --build "$BUILD_DIR" -j "$JOBS"
else
  step "building ${targets[*]} in $BUILD_DIR with $JOBS jobs"
  cmake --build "$BUILD_DIR" -j "$JOBS" --target "${targets[@]}"
fi
done_step
echo "setup: built $BUILD_DIR/viewsphere"
