// The OpenGL 3.3 core context that offscreen drawing runs in: the synthetic
// world's renderer (fixtures/) and the window's figures (ui/gui/) both draw
// into framebuffer objects of such a context. One backend here, headless: EGL
// surfaceless on Mesa llvmpipe or a GPU driver, no display needed. The window
// adds its GLFW backend above (ui/gui/).
#pragma once

#include <memory>
#include <string>

#include "capture/status.h"

namespace viewsphere {

class GlContext {
 public:
  virtual ~GlContext() = default;
  // Makes the context current on the calling thread; the caller serialises
  // the threads that use one context.
  virtual Status MakeCurrent() = 0;
  // Detaches the context from the calling thread.
  virtual void Release() = 0;
  // "llvmpipe (LLVM 15.0.6, 256 bits), OpenGL 4.5 (Core Profile) Mesa 22.3.6".
  virtual const std::string& description() const = 0;
};

// EGL surfaceless + OpenGL 3.3 core, not current on return. kUnavailable,
// saying what to install, when EGL or GL cannot start.
StatusOr<std::unique_ptr<GlContext>> CreateHeadlessGlContext();

// Compiles and links a GLSL program in the current context: its name, or
// kInternal with the compiler's or linker's log.
StatusOr<unsigned> LinkGlProgram(const char* vertex_shader, const char* fragment_shader);

}  // namespace viewsphere
