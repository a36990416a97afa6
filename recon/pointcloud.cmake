# pointcloud: cleanup (automatic + manual edit list) and surface (screened
# Poisson, density trim, image colours) of the dense cloud. Open3D does the
# neighbour searches, outliers, RANSAC, clustering, Poisson and ray casts.
# GLOBAL: the imported target must be visible where viewsphere_recon is linked
# (ui/, tests/, bench/), not only in this directory.
find_package(Open3D REQUIRED GLOBAL)

target_sources(viewsphere_recon PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/cloud_ply.cc
  ${CMAKE_CURRENT_LIST_DIR}/cloud_cleanup.cc
  ${CMAKE_CURRENT_LIST_DIR}/cloud_edits.cc
  ${CMAKE_CURRENT_LIST_DIR}/cloud_session.cc
  ${CMAKE_CURRENT_LIST_DIR}/surface_mesh.cc)
target_link_libraries(viewsphere_recon
  PUBLIC Open3D::Open3D
  PRIVATE nlohmann_json::nlohmann_json)

# Automatic cleanup on a labelled synthetic-world cloud in a session's gauge.
viewsphere_add_test(cloud_cleanup_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/cloud_cleanup_test.cc
  LIBS viewsphere_fixtures_session viewsphere_recon
  TIMEOUT 120)

# Manual edits on constructed clouds, the edit-list JSON and the PLY writer.
viewsphere_add_test(cloud_edits_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/cloud_edits_test.cc
  LIBS viewsphere_recon
  TIMEOUT 60)

# Poisson surfaces of a sphere and the synthetic object against the truth.
viewsphere_add_test(surface_mesh_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/surface_mesh_test.cc
  LIBS viewsphere_recon viewsphere_fixtures
  TIMEOUT 120)

# `viewsphere clean` / `mesh` end to end on a synthetic session, bad inputs.
viewsphere_add_test(cloud_e2e_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/cloud_e2e_test.cc
  LIBS viewsphere_fixtures_session viewsphere_recon
  TIMEOUT 180)

if(VIEWSPHERE_BUILD_BENCH)
  # Cleanup shares and Poisson accuracy on the synthetic world. See docs/cleanup.md.
  add_executable(bench_cleanup ${PROJECT_SOURCE_DIR}/bench/bench_cleanup.cc)
  target_link_libraries(bench_cleanup PRIVATE viewsphere_fixtures_session viewsphere_recon CLI11::CLI11)
  set_target_properties(bench_cleanup PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endif()
