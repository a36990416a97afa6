# tests/: end-to-end tests of the viewsphere executable and test helpers.
# Unit tests live next to the code they test (foo_test.cc).

# The guided loop commands end to end (replay, capture, resume, demo).
viewsphere_add_test(loop_e2e_test
  SOURCES loop_e2e_test.cc
  LIBS viewsphere_fixtures viewsphere_recon
  TIMEOUT 600
  CLI)
# replay --poses (known cameras) end to end: a synthetic walk at its true
# poses, measure's scale from them, resume from the session's copy, every bad
# input refused naming the file, the Middlebury dino ring with its true cameras.
viewsphere_add_test(poses_e2e_test
  SOURCES poses_e2e_test.cc
  LIBS viewsphere_fixtures viewsphere_recon
  TIMEOUT 600
  CLI)
# `viewsphere record` / `session info` end to end.
viewsphere_add_test(record_e2e_test
  SOURCES record_e2e_test.cc
  LIBS viewsphere_capture
  TIMEOUT 300
  CLI)
# replay -> dense -> clean -> mesh -> measure -> export on templeSparseRing
# (real images), judged by the dataset's truth; every export read by its
# users' reader (colmap, Open3D, the Khronos glTF validator, nerfstudio's fields);
# then the model screen's two-point measure and a saved box edit on that session.
viewsphere_add_test(temple_chain_e2e_test
  SOURCES temple_chain_e2e_test.cc
  LIBS viewsphere_recon Open3D::Open3D nlohmann_json::nlohmann_json
  TIMEOUT 600
  CLI)
if(TARGET temple_chain_e2e_test)
  add_dependencies(temple_chain_e2e_test gltf_validator)
endif()

# dense/clean/mesh/measure/export take the session's lock: a second command
# on a session being written is refused and touches nothing.
viewsphere_add_test(post_sfm_lock_e2e_test
  SOURCES post_sfm_lock_e2e_test.cc
  LIBS viewsphere_fixtures_session viewsphere_recon
  TIMEOUT 300
  CLI)

# The include rules of docs/architecture.md on every source file, and the
# check itself on a tiny tree that breaks them (it must name the include).
if(VIEWSPHERE_BUILD_TESTS)
  add_test(NAME layering.IncludeRules
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
  set(_vs_bad_tree ${CMAKE_CURRENT_BINARY_DIR}/layering_violation)
  file(WRITE ${_vs_bad_tree}/recon/sfm/bad.cc "#include \"recon/sfm/camera.h\"\n#include \"guidance/hints.h\"\n")
  file(WRITE ${_vs_bad_tree}/guidance/fine.cc "#include \"recon/sfm/camera.h\"\n")
  add_test(NAME layering.CheckCatchesAnUpwardInclude
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${_vs_bad_tree} -DMIN_FILES=2 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
  set_tests_properties(layering.CheckCatchesAnUpwardInclude PROPERTIES
    PASS_REGULAR_EXPRESSION "recon/sfm/bad.cc \\(room recon/sfm\\) includes \"guidance/hints.h\"; it may include only: capture")
endif()

# scripts/check_skips.py (run by scripts/test.sh after ctest) on authored
# JUnit files: an unlisted skip fails, a listed one passes, a suite whose
# set-up failed fails even when listed.
if(VIEWSPHERE_BUILD_TESTS)
  set(_vs_skips ${CMAKE_CURRENT_SOURCE_DIR}/check_skips)
  set(_vs_skips_run ${_vs_skips}/run_case.sh ${PROJECT_SOURCE_DIR}/scripts/check_skips.py)
  add_test(NAME skips.UnlistedSkipFails COMMAND ${_vs_skips_run} 1
    "FAIL Data.NeedsCamera: skipped \\(no camera on this machine\\)" ${_vs_skips}/junit_one_skip.xml ${_vs_skips}/allow_none.txt)
  add_test(NAME skips.ListedSkipPasses COMMAND ${_vs_skips_run} 0
    "2 tests, 1 allowed skips" ${_vs_skips}/junit_one_skip.xml ${_vs_skips}/allow_camera.txt)
  add_test(NAME skips.SetupFailureFailsEvenWhenListed COMMAND ${_vs_skips_run} 1
    "FAIL Setup.Broken: its suite's set-up failed" ${_vs_skips}/junit.xml ${_vs_skips}/allow_all.txt)
endif()

# Command-line values are refused with a message before anything runs.
viewsphere_add_test(cli_args_test
  SOURCES cli_args_test.cc
  LIBS viewsphere_capture
  TIMEOUT 120
  CLI)

# libFuzzer harnesses; in this build each replays its corpus as a ctest.
add_subdirectory(fuzz)
