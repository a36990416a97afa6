# dense: multi-view stereo SESSION/model -> SESSION/dense/fused.ply. CPU
# PatchMatch (or COLMAP's CUDA patch_match_stereo when available), geometric
# consistency, fusion, COLMAP dense workspace. See docs/dense.md.
# GLOBAL as in pointcloud.cmake: whichever fragment finds it first makes the
# imported target visible where viewsphere_recon is linked.
find_package(Open3D REQUIRED GLOBAL)

target_sources(viewsphere_recon PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/dense_depth_map_io.cc
  ${CMAKE_CURRENT_LIST_DIR}/dense_fusion.cc
  ${CMAKE_CURRENT_LIST_DIR}/dense_patch_match.cc
  ${CMAKE_CURRENT_LIST_DIR}/dense_reconstruction.cc
  ${CMAKE_CURRENT_LIST_DIR}/dense_view_selection.cc)
target_link_libraries(viewsphere_recon PRIVATE Open3D::Open3D)
# The PatchMatch inner loop is the dense step's time: optimise it fully
# whatever the build type (no -ffast-math: the NaN/range checks must hold).
set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/dense_patch_match.cc PROPERTIES COMPILE_OPTIONS "-O3")

# COLMAP array and PLY I/O, view selection, PatchMatch depth against the
# renderer's ground truth, fusion accuracy on the synthetic world.
viewsphere_add_test(dense_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/dense_test.cc
  LIBS viewsphere_recon viewsphere_fixtures_session
  TIMEOUT 120
  LABELS dense)
# The whole step on a session: `viewsphere dense` end to end, the real
# `colmap stereo_fusion` on our workspace, the CUDA path with a fake colmap,
# and bad inputs.
viewsphere_add_test(dense_session_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/dense_session_test.cc
  LIBS viewsphere_recon viewsphere_fixtures_session
  TIMEOUT 120
  LABELS dense)

if(VIEWSPHERE_BUILD_BENCH)
  # Accuracy/completeness/F-score and time per view on the synthetic world and
  # templeSparseRing. See docs/dense.md.
  add_executable(bench_dense ${PROJECT_SOURCE_DIR}/bench/bench_dense.cc)
  target_link_libraries(bench_dense PRIVATE viewsphere_recon viewsphere_fixtures_session CLI11::CLI11)
  target_compile_definitions(bench_dense PRIVATE VIEWSPHERE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(bench_dense PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endif()
