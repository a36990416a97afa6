# folder:, video: and libcamera: backends, and the shot quality gate.
target_sources(viewsphere_capture PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/folder_source.cc
  ${CMAKE_CURRENT_LIST_DIR}/video_source.cc
  ${CMAKE_CURRENT_LIST_DIR}/libcamera_source.cc
  ${CMAKE_CURRENT_LIST_DIR}/quality_gate.cc)
target_link_libraries(viewsphere_capture PRIVATE PkgConfig::LIBCAMERA)

viewsphere_add_test(folder_source_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/folder_source_test.cc
  LIBS viewsphere_capture
  TIMEOUT 60)
viewsphere_add_test(video_source_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/video_source_test.cc
  LIBS viewsphere_capture
  TIMEOUT 60)
# Includes libcamera_source.h, which names libcamera types.
viewsphere_add_test(libcamera_source_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/libcamera_source_test.cc
  LIBS viewsphere_capture PkgConfig::LIBCAMERA
  TIMEOUT 60)
viewsphere_add_test(quality_gate_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/quality_gate_test.cc
  LIBS viewsphere_capture
  TIMEOUT 60)
# End to end: runs the built `viewsphere cameras --json`.
viewsphere_add_test(cameras_cli_test
  SOURCES ${PROJECT_SOURCE_DIR}/ui/cmd_cameras_test.cc
  LIBS viewsphere_capture
  TIMEOUT 60)
if(TARGET cameras_cli_test)
  add_dependencies(cameras_cli_test viewsphere)
endif()

if(VIEWSPHERE_BUILD_BENCH)
  # Frames/s and copies per frame of the folder: and video: replays.
  add_executable(bench_replay ${PROJECT_SOURCE_DIR}/bench/bench_replay.cc)
  target_link_libraries(bench_replay PRIVATE viewsphere_capture)
  set_target_properties(bench_replay PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endif()
