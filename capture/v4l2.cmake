# V4L2 backend on libv4l2. Device calls go through an injectable syscall table
# (v4l2_syscalls.h) so that tests can serve a simulated camera.
target_sources(viewsphere_capture PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/v4l2_source.cc
  ${CMAKE_CURRENT_LIST_DIR}/v4l2_syscalls.cc
)
target_link_libraries(viewsphere_capture PRIVATE PkgConfig::LIBV4L2)

if(VIEWSPHERE_BUILD_TESTS)
  # A simulated V4L2 camera (memfd-backed buffers) for tests on machines
  # without /dev/video*.
  add_library(viewsphere_v4l2_fake STATIC ${CMAKE_CURRENT_LIST_DIR}/v4l2_fake_device.cc)
  target_link_libraries(viewsphere_v4l2_fake PUBLIC viewsphere_capture)

  viewsphere_add_test(v4l2_source_test
    SOURCES ${CMAKE_CURRENT_LIST_DIR}/v4l2_source_test.cc
    LIBS viewsphere_v4l2_fake viewsphere_capture
    TIMEOUT 60
    LABELS capture)
endif()
