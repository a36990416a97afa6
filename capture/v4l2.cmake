# V4L2 backend on libv4l2.
target_sources(viewsphere_capture PRIVATE ${CMAKE_CURRENT_LIST_DIR}/v4l2_source.cc)
target_link_libraries(viewsphere_capture PRIVATE PkgConfig::LIBV4L2)
