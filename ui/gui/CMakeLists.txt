# ui/gui/: the window's drawing, behind a GL context that is headless (EGL,
# capture/gl_context.h) in tests and `viewsphere report`: Scenes of plain data
# (points, lines, triangles), their renderer (an offscreen framebuffer), the
# figures the screens show (certainty icosahedron, cameras, clouds, meshes)
# and the session report. The GLFW window and Dear ImGui screens come on top.
# May include: capture/, recon/, guidance/, fixtures/, ui/session/. Never ui/cli/.
add_library(viewsphere_ui_gui STATIC
  scene.cc
  offscreen_target.cc
  scene_renderer.cc
  figures.cc
  report.cc
  imgui_layer.cc
  capture_screen.cc
  capture_app.cc
  window.cc
  live_app.cc
  step_runner.cc
  model_screen.cc
  model_app.cc)
target_link_libraries(viewsphere_ui_gui
  PUBLIC viewsphere_ui_session viewsphere_capture PkgConfig::IMGUI PkgConfig::GLFW
  PRIVATE Open3D::Open3D ${CMAKE_DL_LIBS})

# The renderer against ViewCamera's projection, and the figures' colours on
# the drawn pixels (headless GL).
viewsphere_add_test(scene_renderer_test
  SOURCES scene_renderer_test.cc
  LIBS viewsphere_ui_gui
  TIMEOUT 120
  LABELS gui)
# The capture screen drawn headless: the arrow on the pixels, the banner, the
# strip, the icosahedron, buttons and keys.
viewsphere_add_test(capture_screen_test
  SOURCES capture_screen_test.cc
  LIBS viewsphere_ui_gui
  TIMEOUT 120
  LABELS gui)
# `viewsphere report` on a rendered session: the pictures show what the
# session holds, the page lists every rejected or failed shot; bad sessions.
viewsphere_add_test(report_test
  SOURCES report_test.cc
  LIBS viewsphere_ui_gui viewsphere_fixtures_session
  TIMEOUT 300
  LABELS gui
  CLI)
# `viewsphere demo --script --screenshots`: the capture screen over the demo's
# walk, checked on the screenshots' pixels against the loop's data.
viewsphere_add_test(capture_app_test
  SOURCES capture_app_test.cc
  LIBS viewsphere_ui_gui
  TIMEOUT 900
  LABELS gui
  CLI)
# The model screen driven by mouse and keys on a ground-truth session with a
# labelled dense cloud: viewer, cleanup tools against the points they must
# remove, undo/redo, `clean --edits` of the GUI's list, the two-point measure,
# steps with Cancel; on a plain-object session the shots view's strokes by
# mouse (scribbles.json) and Segment with strokes through `viewsphere segment`.
viewsphere_add_test(model_screen_test
  SOURCES model_screen_test.cc
  LIBS viewsphere_ui_gui viewsphere_fixtures_session Open3D::Open3D
  TIMEOUT 600
  LABELS gui
  CLI)
