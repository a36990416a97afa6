# sfm: the incremental SfM engine. Per-shot work in process (OpenCV SIFT,
# matching, essential-matrix and PnP RANSAC, triangulation, Ceres bundle
# adjustment) into a COLMAP database and model; COLMAP for the reference BA.
find_package(Ceres REQUIRED)

# The engine's model is the lead's SparseModel: make sure its reader/writer
# is in the library.
get_target_property(_vs_recon_sources viewsphere_recon SOURCES)
if(NOT _vs_recon_sources MATCHES "colmap_model\\.cc")
  target_sources(viewsphere_recon PRIVATE ${CMAKE_CURRENT_LIST_DIR}/colmap_model.cc)
endif()

target_sources(viewsphere_recon PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/incremental_sfm.cc
  ${CMAKE_CURRENT_LIST_DIR}/sfm_bundle.cc
  ${CMAKE_CURRENT_LIST_DIR}/sfm_camera.cc
  ${CMAKE_CURRENT_LIST_DIR}/sfm_database.cc
  ${CMAKE_CURRENT_LIST_DIR}/sfm_eval.cc
  ${CMAKE_CURRENT_LIST_DIR}/sfm_features.cc
  ${CMAKE_CURRENT_LIST_DIR}/sfm_geometry.cc)
target_link_libraries(viewsphere_recon
  PUBLIC Eigen3::Eigen
  PRIVATE Ceres::ceres SQLite::SQLite3 nlohmann_json::nlohmann_json)

# Building blocks on synthetic data and one real image pair (seconds).
viewsphere_add_test(sfm_geometry_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/sfm_geometry_test.cc
  LIBS viewsphere_recon
  TIMEOUT 60)
# SIFT keypoint convention and bias, guided matching (one real image pair).
viewsphere_add_test(sfm_features_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/sfm_features_test.cc
  LIBS viewsphere_recon
  TIMEOUT 60)
# The engine on templeSparseRing with the ground truth, its outcomes and
# colmap failures (fake colmap scripts on PATH), and COLMAP reading its output.
viewsphere_add_test(incremental_sfm_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/incremental_sfm_test.cc
  LIBS viewsphere_recon
  TIMEOUT 240)

if(VIEWSPHERE_BUILD_BENCH)
  # Per-shot latency on templeSparseRing and the snowmiku replay, against
  # COLMAP's exhaustive pipeline. See docs/sfm.md.
  add_executable(bench_sfm ${PROJECT_SOURCE_DIR}/bench/bench_sfm.cc)
  target_link_libraries(bench_sfm PRIVATE viewsphere_guidance viewsphere_fixtures viewsphere_recon CLI11::CLI11)
  target_compile_definitions(bench_sfm PRIVATE VIEWSPHERE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(bench_sfm PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endif()
