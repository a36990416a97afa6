# capture/: frame sources, intrinsics, the shot quality gate and the session
# store. The lowest layer: includes nothing from recon/, guidance/ or ui/.
add_library(viewsphere_capture STATIC
  status.cc
  controls.cc
  exif.cc
  frame_source.cc
  frame_queue.cc
  source_registry.cc
  memory.cc
  uri.cc
  image_header.cc
  stats.cc
)
target_include_directories(viewsphere_capture PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(viewsphere_capture
  PUBLIC ${OpenCV_LIBS} Eigen3::Eigen Threads::Threads nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::EXIV2)
target_include_directories(viewsphere_capture SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

# Each piece lists its own sources and tests in a fragment of its own.
include(${CMAKE_CURRENT_SOURCE_DIR}/aravis.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/v4l2.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/replay.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/session.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/intrinsics.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/gl.cmake)

viewsphere_add_test(capture_core_test
  SOURCES frame_source_test.cc frame_queue_test.cc exif_test.cc stats_test.cc
    uri_test.cc image_header_test.cc
  LIBS viewsphere_capture PkgConfig::EXIV2)
# Allocator settings in a process of their own (they are process-wide).
viewsphere_add_test(memory_test
  SOURCES memory_test.cc
  LIBS viewsphere_capture)
