# folder:, video: and libcamera: backends, and the shot quality gate.
target_sources(viewsphere_capture PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/folder_source.cc
  ${CMAKE_CURRENT_LIST_DIR}/video_source.cc
  ${CMAKE_CURRENT_LIST_DIR}/libcamera_source.cc)
target_link_libraries(viewsphere_capture PRIVATE PkgConfig::LIBCAMERA)
