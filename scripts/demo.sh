#!/usr/bin/env bash
# The main job on a built-in default: set up, then record 30 frames from the
# in-process Aravis fake camera into a session and print its summary.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
SESSION=${SESSION:-demo-session}
./build/viewsphere record --camera aravis:Fake_1 --session "$SESSION" --count 30
./build/viewsphere session info "$SESSION"
