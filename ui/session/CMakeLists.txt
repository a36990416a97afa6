# ui/session/: the session controller shared by every front end (the CLI
# today, the window next): SessionLoop binds the capture loop to a session
# folder; RunSimulatedOperator drives it with the synthetic world's person.
# May include: capture/, recon/, guidance/, fixtures/. Never ui/cli/ or ui/gui/.
add_library(viewsphere_ui_session STATIC
  session_loop.cc
  live_capture.cc
  operator_run.cc)
target_link_libraries(viewsphere_ui_session
  PUBLIC viewsphere_guidance viewsphere_recon viewsphere_fixtures viewsphere_capture)

# SessionLoop::RemoveShot on a rendered synthetic session through the real SfM.
viewsphere_add_test(session_loop_test
  SOURCES session_loop_test.cc
  LIBS viewsphere_ui_session viewsphere_fixtures_session
  TIMEOUT 600)
