# measure: the model's metric scale (EXIF eq. 1 of seed 002, ArUco markers,
# a reference length), the object's dimensions, and exports (COLMAP, PLY,
# OBJ, glTF, nerfstudio). See docs/measure.md.
find_package(Open3D REQUIRED)
target_sources(viewsphere_recon PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/scale_estimation.cc
  ${CMAKE_CURRENT_LIST_DIR}/measure.cc
  ${CMAKE_CURRENT_LIST_DIR}/model_export.cc)
target_link_libraries(viewsphere_recon PRIVATE Open3D::Open3D nlohmann_json::nlohmann_json)

# Eq. 1 by hand, markers on a synthetic session, reference lengths, dimensions
# against the synthetic truth, bad inputs.
viewsphere_add_test(measure_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/scale_estimation_test.cc ${CMAKE_CURRENT_LIST_DIR}/measure_test.cc
  LIBS viewsphere_fixtures_session Open3D::Open3D
  TIMEOUT 120)
# Exports read back by colmap model_converter, Open3D and a JSON parser; the CLI end to end.
viewsphere_add_test(model_export_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/model_export_test.cc
  LIBS viewsphere_fixtures_session Open3D::Open3D
  TIMEOUT 120)

if(VIEWSPHERE_BUILD_BENCH)
  # Relative error of the object's height per scale source: synthetic world
  # (EXIF, marker), templeSparseRing (reference length), kermit (EXIF).
  add_executable(bench_measure ${PROJECT_SOURCE_DIR}/bench/bench_measure.cc)
  target_link_libraries(bench_measure PRIVATE viewsphere_fixtures_session viewsphere_recon CLI11::CLI11)
  target_compile_definitions(bench_measure PRIVATE VIEWSPHERE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(bench_measure PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endif()
