#!/usr/bin/env bash
# Issue 14, benchmark 4: Middlebury's dinoSparseRing (16 views, an untextured
# ceramic dinosaur on black) through the silhouette chain, from the command
# line: its ground-truth K, R, t written as a COLMAP text model, `replay
# --poses` (cameras kept fixed, metric), `segment` (automatic masks), `hull`
# (visual hull) and `hull --photo`, each followed by `measure`, then `mesh`
# (the hull's own mesh: there is no dense cloud); prints the
# masks' IoU against the dataset's own silhouette recipe (bench_segment) and
# the measured size against the dataset's bounding box.
#   bench/dino_chain.sh [BUILD_DIR] [WORK_DIR]
set -euo pipefail
build=${1:-build}
work=${2:-/tmp/vs_dino_chain}
data=${VIEWSPHERE_DINO:-$(cd "$(dirname "$0")/../.." && pwd)/shared/datasets/middlebury_dinoSparseRing}
vs="$build/viewsphere"
[[ -f "$data/dinoSR_par.txt" ]] || { echo "dino_chain: $data/dinoSR_par.txt not found (set VIEWSPHERE_DINO)" >&2; exit 2; }
rm -rf "$work"
mkdir -p "$work"
seconds() { python3 -c 'import time; print(time.monotonic())'; }
step() {  # name, command...: runs it quietly, prints its time
  local name=$1; shift
  local t0; t0=$(seconds)
  if ! "$@" > "$work/$name.out" 2> "$work/$name.err"; then
    echo "dino_chain: $name failed; see $work/$name.err" >&2; tail -5 "$work/$name.err" >&2; exit 1
  fi
  python3 -c "print(f'  {\"$name\":<12} {$(seconds) - $t0:7.1f} s')"
}
echo "dinoSparseRing: $data"
step poses "$vs" bench poses-from-middlebury "$data/dinoSR_par.txt" "$work/poses"
step replay "$vs" replay "$data" --session "$work/session" --poses "$work/poses" --poses-unit m
step segment "$vs" segment "$work/session"
step hull "$vs" hull "$work/session" --depth 7
step measure "$vs" measure "$work/session" --json
cp "$work/measure.out" "$work/measure_hull.json"
cp "$work/session/hull/hull.json" "$work/hull_visual.json"
step photo_hull "$vs" hull "$work/session" --depth 7 --photo
step measure "$vs" measure "$work/session" --json
cp "$work/measure.out" "$work/measure_photo.json"
step mesh "$vs" mesh "$work/session"
grep -hE "cut at the support plane" "$work/hull.out" | sed 's/^/  visual hull: /' || true
grep -hE "^mesh|hull" "$work/mesh.out" | head -3 | sed 's/^/  mesh: /'
grep -E "shots registered" "$work/replay.out" | sed 's/^/  /'
"$build/bench/bench_segment" --views 2 --width 160 --height 120 --dino-session "$work/session" 2>/dev/null |
  grep -E "^\| (masks|---|dinoSparseRing)" | sed 's/^/  /'
python3 - "$work" <<'PY'
import json, sys
work = sys.argv[1]
# README_middlebury.txt: the tight bounding box, metres; the ring's axis is y.
lo = (-0.061897, -0.018874, -0.057845)
hi = (0.010897, 0.068227, 0.015495)
size = [1000 * (h - l) for l, h in zip(lo, hi)]
height_true = size[1]
footprint_true = sorted([size[0], size[2]], reverse=True)
print(f"  ground truth box: {size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f} mm (x, y = up, z); height {height_true:.1f} mm")
print("  | surface | volume (cm^3) | height mm (err) | footprint mm (larger, smaller) | scale source |")
print("  |---|---|---|---|---|")
visual = json.load(open(f"{work}/hull_visual.json"))
photo = json.load(open(f"{work}/session/hull/hull.json"))
for name, measure_file, volume in (("visual hull", "measure_hull.json", visual["volume"]),
                                   ("photo hull", "measure_photo.json", photo["volume"])):
    m = json.load(open(f"{work}/{measure_file}"))
    d = m["dimensions_mm"]
    err = 100 * (d["height"] / height_true - 1)
    foot = sorted([d["width"], d["depth"]], reverse=True)
    print(f"  | {name} ({m['points_source']}) | {volume * 1e6:.1f} | {d['height']:.1f} ({err:+.1f} %) | "
          f"{foot[0]:.1f}, {foot[1]:.1f} (box {footprint_true[0]:.1f}, {footprint_true[1]:.1f}) | {m.get('scale_source')} |")
PY
