#!/usr/bin/env bash
# The main job on a built-in default, no camera or data needed: set up, run
# the whole guided capture on the synthetic world (a simulated person follows
# the hints, every shot goes through the real SfM), then densify, clean, mesh
# and measure the result.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
# A new session folder each run (viewsphere-demo, viewsphere-demo-2, ...) unless SESSION is given.
if [[ -z "${SESSION:-}" ]]; then
  SESSION=viewsphere-demo
  n=2
  while [[ -e "$SESSION" ]]; do SESSION="viewsphere-demo-$n"; n=$((n + 1)); done
fi
./build/viewsphere demo --session "$SESSION"
./build/viewsphere dense "$SESSION"
./build/viewsphere clean "$SESSION"
./build/viewsphere mesh "$SESSION"
./build/viewsphere measure "$SESSION"
echo "session: $SESSION (model/, dense/cleaned.ply, mesh/mesh.ply, measure.json)"
