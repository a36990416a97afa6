# ui/: the viewsphere executable and its subcommands (CLI11). The CLI binds the
# same Options structs the lower layers define.
add_executable(viewsphere
  main.cc
  terminal.cc
  session_loop.cc
  cmd_loop.cc
  cmd_demo.cc
  operator_run.cc
  cmd_cameras.cc
  cmd_record.cc
  cmd_session.cc
  cmd_calibrate.cc
  cmd_bench.cc
  bench_guidance.cc
  cmd_dense.cc
  cmd_clean.cc
  cmd_mesh.cc
  cmd_measure.cc
  cmd_export.cc
)
target_link_libraries(viewsphere PRIVATE
  viewsphere_guidance viewsphere_recon viewsphere_fixtures viewsphere_capture
  CLI11::CLI11 spdlog::spdlog)
# build/viewsphere, where the README and scripts expect it.
set_target_properties(viewsphere PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
