# recon/: COLMAP driven as a subprocess, COLMAP models and database.
# Depends on capture/ only; never includes guidance/ or ui/.
add_library(viewsphere_recon STATIC
  colmap_runner.cc
  colmap_database.cc
  colmap_model.cc
  object_volume.cc
  session_model.cc
)
target_link_libraries(viewsphere_recon
  PUBLIC viewsphere_capture
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json)

# Runner outcomes with fake colmap scripts; the database reader and the EXIF
# focal prior against the real colmap 3.8.
viewsphere_add_test(recon_colmap_test
  SOURCES colmap_runner_test.cc colmap_database_test.cc
  LIBS viewsphere_recon SQLite::SQLite3
  TIMEOUT 120)

# COLMAP binary/text models, checked against the real `colmap model_converter`.
viewsphere_add_test(recon_colmap_model_test
  SOURCES colmap_model_test.cc
  LIBS viewsphere_recon
  TIMEOUT 120)
include(${CMAKE_CURRENT_SOURCE_DIR}/sfm.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/live.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/dense.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/pointcloud.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/measure.cmake)
