# Session store (crash-safe shot folder), the recorder behind `viewsphere
# record`, their tests and the save benchmark.
target_sources(viewsphere_capture PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/durable_file.cc
  ${CMAKE_CURRENT_LIST_DIR}/session_store.cc
  ${CMAKE_CURRENT_LIST_DIR}/session_recorder.cc)

viewsphere_add_test(session_store_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/session_store_test.cc
  LIBS viewsphere_capture PkgConfig::EXIV2
  TIMEOUT 120)
# Forks recorders and SIGKILLs them at random moments (seeded).
# The durable-write helper and the session lock (forks writers it kills).
viewsphere_add_test(durable_file_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/durable_file_test.cc
  LIBS viewsphere_capture
  TIMEOUT 60)
viewsphere_add_test(session_crash_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/session_crash_test.cc
  LIBS viewsphere_capture
  TIMEOUT 120)
viewsphere_add_test(session_recorder_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/session_recorder_test.cc
  LIBS viewsphere_capture
  TIMEOUT 120)
