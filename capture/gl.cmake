# The headless OpenGL context (EGL surfaceless) offscreen drawing runs in:
# the synthetic world's renderer and the window's figures.
target_sources(viewsphere_capture PRIVATE ${CMAKE_CURRENT_LIST_DIR}/gl_context.cc)
target_link_libraries(viewsphere_capture PUBLIC PkgConfig::EGL PkgConfig::OPENGL)
