# live: pose localization of preview frames against the engine's sparse model
# (SIFT of the frame vs one descriptor per model point, PnP RANSAC) and the
# prediction whether a shot taken now would register. See docs/live_pose.md.
target_sources(viewsphere_recon PRIVATE ${CMAKE_CURRENT_LIST_DIR}/live_localizer.cc)

# A ring of synthetic renders through the engine: a held-out frame localized
# like the engine registers it, negatives, Update racing Localize, bad input.
viewsphere_add_test(live_localizer_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/live_localizer_test.cc
  LIBS viewsphere_recon viewsphere_fixtures
  TIMEOUT 120)

if(VIEWSPHERE_BUILD_BENCH)
  # Live pose rate (one core) and precision/recall of the registration
  # prediction against real registrations, synthetic world and snowmiku.
  add_executable(bench_live_pose ${PROJECT_SOURCE_DIR}/bench/bench_live_pose.cc)
  target_link_libraries(bench_live_pose PRIVATE viewsphere_recon viewsphere_fixtures CLI11::CLI11)
  target_compile_definitions(bench_live_pose PRIVATE VIEWSPHERE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(bench_live_pose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endif()
