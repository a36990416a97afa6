# ui/cli/: the viewsphere executable and its subcommands (CLI11). The CLI binds
# the same Options structs the lower layers define; the loop commands run on
# ui/session/. bench/ holds the subcommands that are benchmarks.
# May include: capture/, recon/, guidance/, fixtures/, ui/session/, ui/gui/.
add_executable(viewsphere
  main.cc
  terminal.cc
  cmd_loop.cc
  cmd_demo.cc
  cmd_cameras.cc
  cmd_record.cc
  cmd_session.cc
  cmd_calibrate.cc
  cmd_dense.cc
  cmd_clean.cc
  cmd_mesh.cc
  cmd_segment.cc
  cmd_hull.cc
  cmd_measure.cc
  cmd_export.cc
  cmd_report.cc
  cmd_gui.cc
  bench/cmd_bench.cc
  bench/guidance_bench.cc
  bench/gui_bench.cc
  bench/poses_bench.cc)
target_link_libraries(viewsphere PRIVATE viewsphere_ui_gui viewsphere_ui_session viewsphere_fixtures_session Open3D::Open3D
  CLI11::CLI11)
# build/viewsphere, where the README and scripts expect it.
set_target_properties(viewsphere PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# End to end: runs the built `viewsphere cameras --json`.
viewsphere_add_test(cameras_cli_test
  SOURCES cmd_cameras_test.cc
  LIBS viewsphere_capture
  TIMEOUT 60
  CLI)
# End to end: `viewsphere bench guidance --json --runs 2`.
viewsphere_add_test(bench_guidance_test
  SOURCES bench/guidance_bench_test.cc
  LIBS viewsphere_capture
  TIMEOUT 300
  CLI)
# End to end: `viewsphere bench operator` with a tiny budget; its figures parse and add up.
viewsphere_add_test(bench_operator_test
  SOURCES bench/operator_bench_test.cc
  LIBS viewsphere_capture
  TIMEOUT 300
  CLI)
# End to end: `viewsphere bench gui` with a tiny budget; its rows add up.
viewsphere_add_test(bench_gui_test
  SOURCES bench/gui_bench_test.cc
  LIBS viewsphere_capture
  TIMEOUT 300
  LABELS gui
  CLI)
# The catch-all around every subcommand.
viewsphere_add_test(cli_guard_test
  SOURCES guard_test.cc
  LIBS viewsphere_capture
  TIMEOUT 30)
