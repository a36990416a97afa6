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
