# Session store (crash-safe shot folder), the recorder behind `viewsphere
# record`, their tests and the save benchmark.
target_sources(viewsphere_capture PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/session_store.cc
  ${CMAKE_CURRENT_LIST_DIR}/session_recorder.cc)

viewsphere_add_test(session_store_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/session_store_test.cc
  LIBS viewsphere_capture PkgConfig::EXIV2
  TIMEOUT 120)
# Forks recorders and SIGKILLs them at random moments (seeded).
viewsphere_add_test(session_crash_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/session_crash_test.cc
  LIBS viewsphere_capture
  TIMEOUT 120)
viewsphere_add_test(session_recorder_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/session_recorder_test.cc
  LIBS viewsphere_capture
  TIMEOUT 120)
# End to end: runs the built `viewsphere record` / `session info`.
viewsphere_add_test(record_e2e_test
  SOURCES ${PROJECT_SOURCE_DIR}/tests/record_e2e_test.cc
  LIBS viewsphere_capture
  TIMEOUT 300)
if(TARGET record_e2e_test)
  add_dependencies(record_e2e_test viewsphere)
endif()

if(VIEWSPHERE_BUILD_BENCH)
  add_executable(bench_session ${PROJECT_SOURCE_DIR}/bench/bench_session.cc)
  target_link_libraries(bench_session PRIVATE viewsphere_capture)
  target_compile_definitions(bench_session PRIVATE VIEWSPHERE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(bench_session PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endif()
