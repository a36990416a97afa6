# Aravis (GenICam GigE Vision / USB3 Vision) backend.
target_sources(viewsphere_capture PRIVATE ${CMAKE_CURRENT_LIST_DIR}/aravis_source.cc)
target_link_libraries(viewsphere_capture PRIVATE PkgConfig::ARAVIS)
