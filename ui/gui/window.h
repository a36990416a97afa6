// The window backend of GlContext: a GLFW 3.3 window with an OpenGL 3.3 core
// context. Screens are drawn offscreen in its context exactly as headless
// (ImGuiLayer, SceneRenderer) and the finished frame is shown with Present,
// so what a test reads from a screenshot is what the window shows.
#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "capture/gl_context.h"
#include "capture/status.h"
#include "ui/gui/imgui_layer.h"

struct GLFWwindow;

namespace viewsphere {

class GlfwWindow : public GlContext {
 public:
  // kUnavailable when no display can be opened (DISPLAY unset, no X server):
  // the message says how to draw without one.
  static StatusOr<std::unique_ptr<GlfwWindow>> Open(int width, int height, const std::string& title);
  ~GlfwWindow() override;

  Status MakeCurrent() override;
  void Release() override;
  const std::string& description() const override { return description_; }

  // The person's input since the last call (cursor, buttons, typed characters);
  // false once they closed the window.
  bool Poll(GuiInput* input);
  // Shows `frame` (BGR, the window's size or scaled to it) and swaps; with
  // `shown`, also reads back what the window now holds.
  Status Present(const cv::Mat& frame, cv::Mat* shown = nullptr);
  // What the window's close button does (the next Poll returns false); scripts use it.
  void RequestClose();

 private:
  GlfwWindow() = default;
  static void OnChar(GLFWwindow* window, unsigned int codepoint);
  static void OnKey(GLFWwindow* window, int key, int scancode, int action, int mods);
  static void OnScroll(GLFWwindow* window, double dx, double dy);
  GLFWwindow* window_ = nullptr;
  std::string description_;
  std::string typed_;
  float wheel_ = 0.0f;
  unsigned texture_ = 0, read_fbo_ = 0;
  int texture_width_ = 0, texture_height_ = 0;
};

}  // namespace viewsphere
