# tests/: end-to-end tests of the viewsphere executable and test helpers.
# Unit tests live next to the code they test (foo_test.cc).

# The guided loop commands end to end (replay, capture, resume, demo).
viewsphere_add_test(loop_e2e_test
  SOURCES loop_e2e_test.cc
  LIBS viewsphere_fixtures viewsphere_recon
  TIMEOUT 600)
if(TARGET loop_e2e_test)
  add_dependencies(loop_e2e_test viewsphere)
endif()
