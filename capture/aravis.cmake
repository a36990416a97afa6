# Aravis (GenICam GigE Vision / USB3 Vision) backend.
target_sources(viewsphere_capture PRIVATE ${CMAKE_CURRENT_LIST_DIR}/aravis_source.cc)
target_link_libraries(viewsphere_capture PRIVATE PkgConfig::ARAVIS)

# Test and benchmark helper: runs arv-fake-gv-camera-0.8 on loopback.
if(VIEWSPHERE_BUILD_TESTS OR VIEWSPHERE_BUILD_BENCH)
  add_library(viewsphere_aravis_testing STATIC ${CMAKE_CURRENT_LIST_DIR}/aravis_fake_gv.cc)
  target_link_libraries(viewsphere_aravis_testing PUBLIC viewsphere_capture PkgConfig::ARAVIS)
endif()

# In-process fake camera (Fake_1) and a killed GigE Vision fake on loopback.
viewsphere_add_test(aravis_source_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/aravis_source_test.cc
  LIBS viewsphere_aravis_testing
  TIMEOUT 120)
