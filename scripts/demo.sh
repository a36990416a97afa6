#!/usr/bin/env bash
# The main job on a built-in default: set up, then record 30 frames from the
# in-process Aravis fake camera into a session and print its summary.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
SESSION=${SESSION:-demo-session}
# The fake camera scrolls its test pattern ~40 px per frame: skip the motion check.
./build/viewsphere record --camera aravis:Fake_1 --session "$SESSION" --count 30 --interval 0.1 --no-motion-check
./build/viewsphere session info "$SESSION"
