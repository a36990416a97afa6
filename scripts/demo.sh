#!/usr/bin/env bash
# The main job on a built-in default, no camera or data needed: set up (builds
# only the viewsphere executable), run the whole guided capture on the
# synthetic world (a simulated person follows the hints, every shot goes
# through the real SfM), then densify, clean, mesh and measure the result, and
# write SESSION/report.html with pictures of it.
# Each step prints what it does and how long it took.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh viewsphere
# A new session folder each run (viewsphere-demo, viewsphere-demo-2, ...) unless SESSION is given.
if [[ -z "${SESSION:-}" ]]; then
  SESSION=viewsphere-demo
  n=2
  while [[ -e "$SESSION" ]]; do SESSION="viewsphere-demo-$n"; n=$((n + 1)); done
fi
run() {
  local start=$SECONDS
  echo "demo: $1"
  shift
  "$@"
  echo "demo:   done in $((SECONDS - start)) s"
}
run "guided capture on the synthetic world into $SESSION" ./build/viewsphere demo --session "$SESSION"
run "dense point cloud" ./build/viewsphere dense "$SESSION"
run "cleanup (outliers, table plane, background)" ./build/viewsphere clean "$SESSION"
run "surface mesh" ./build/viewsphere mesh "$SESSION"
run "size in real units" ./build/viewsphere measure "$SESSION"
run "report with pictures (drawn offscreen)" ./build/viewsphere report "$SESSION"
echo "session: $SESSION (model/, dense/cleaned.ply, mesh/mesh.ply, measure.json)"
echo "open this in a browser: $(cd "$SESSION" && pwd)/report.html"
