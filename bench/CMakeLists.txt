# bench/: benchmarks that print figures (build/bench/bench_*). Commands and
# the figures they printed: docs/benchmarks.md. Benchmarks that are
# subcommands of viewsphere (`viewsphere bench guidance|operator`) live in
# ui/cli/bench/. Speed and memory targets are checked here, never in ctest.

# Adds bench_NAME from bench_NAME.cc, linked to the listed libraries, built
# into build/bench/.
function(viewsphere_add_bench name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_compile_definitions(${name} PRIVATE VIEWSPHERE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()

# Frames/s delivered to the app thread and copies per frame, in-process and GigE fakes.
viewsphere_add_bench(bench_aravis viewsphere_aravis_testing)
# Frames/s and copies per frame of the folder: and video: replays.
viewsphere_add_bench(bench_replay viewsphere_capture)
# Time to save one 1920x1080 shot into a session (encode, EXIF, fsyncs, journal).
viewsphere_add_bench(bench_session viewsphere_capture)
# Per-shot latency on templeSparseRing and the snowmiku replay, against
# COLMAP's exhaustive pipeline. See docs/sfm.md.
viewsphere_add_bench(bench_sfm viewsphere_guidance viewsphere_fixtures viewsphere_recon_sfm CLI11::CLI11)
# Live pose rate (one core) and precision/recall of the registration
# prediction against real registrations, synthetic world and snowmiku.
viewsphere_add_bench(bench_live_pose viewsphere_recon_sfm viewsphere_fixtures CLI11::CLI11)
# Accuracy/completeness/F-score and time per view on the synthetic world and
# templeSparseRing. See docs/dense.md.
viewsphere_add_bench(bench_dense viewsphere_recon_dense viewsphere_fixtures_session CLI11::CLI11)
# Octree visual hull and its mesh: time vs views, image size, depth (analytic
# sphere masks). See docs/hull.md.
viewsphere_add_bench(bench_hull viewsphere_recon_hull Open3D::Open3D CLI11::CLI11)
# Mask IoU of `segment` (automatic guess, co-segmentation after strokes on
# 1, 2, 4 shots) on the synthetic plain object and dinoSparseRing. See docs/segment.md.
viewsphere_add_bench(bench_segment viewsphere_recon_segment viewsphere_fixtures_session CLI11::CLI11 nlohmann_json::nlohmann_json)
# Cleanup shares and Poisson accuracy on the synthetic world. See docs/cleanup.md.
viewsphere_add_bench(bench_cleanup viewsphere_fixtures_session viewsphere_recon_cloud CLI11::CLI11)
# Relative error of the object's height per scale source: synthetic world
# (EXIF, marker), templeSparseRing (reference length), kermit (EXIF).
viewsphere_add_bench(bench_measure viewsphere_fixtures_session viewsphere_recon_measure CLI11::CLI11)
# Issue 14's benchmarks 2 and 5 on the synthetic plain object with true masks:
# dense alone, visual hull, photo hull, filled cloud against the true surface
# (F-score, volume IoU), and the hull's time at 50 shots ~1 MP, depth 8. See docs/hull.md.
viewsphere_add_bench(bench_silhouettes viewsphere_recon_hull viewsphere_recon_dense viewsphere_fixtures_session
                     Open3D::Open3D CLI11::CLI11)
