#include "ui/gui/window.h"

#include <cstdlib>
#include <mutex>

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <opencv2/imgproc.hpp>

namespace viewsphere {
namespace {

std::string& LastGlfwError() {
  static std::string error;
  return error;
}
void OnGlfwError(int code, const char* description) {
  LastGlfwError() = std::string(description ? description : "?") + " (GLFW error " + std::to_string(code) + ")";
}

std::string NoDisplay(const std::string& why) {
  return "no display for the window: " + why +
         "; run it under `xvfb-run -a`, draw the screens offscreen (--screenshots DIR for capture and demo, "
         "--offscreen for gui), or look at a session with `viewsphere report DIR`";
}

}  // namespace

StatusOr<std::unique_ptr<GlfwWindow>> GlfwWindow::Open(int width, int height, const std::string& title) {
  glfwSetErrorCallback(OnGlfwError);
  const char* display = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  if ((display == nullptr || *display == '\0') && (wayland == nullptr || *wayland == '\0'))
    return Status(StatusCode::kUnavailable, NoDisplay("DISPLAY is not set"));
  if (!glfwInit()) return Status(StatusCode::kUnavailable, NoDisplay(LastGlfwError()));
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
  std::unique_ptr<GlfwWindow> window(new GlfwWindow());
  window->window_ = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
  if (!window->window_) {
    glfwTerminate();
    return Status(StatusCode::kUnavailable, NoDisplay("the window could not be created: " + LastGlfwError()));
  }
  glfwSetWindowUserPointer(window->window_, window.get());
  glfwSetCharCallback(window->window_, OnChar);
  glfwSetKeyCallback(window->window_, OnKey);
  glfwSetScrollCallback(window->window_, OnScroll);
  VS_RETURN_IF_ERROR(window->MakeCurrent());
  glfwSwapInterval(0);  // the screens pace themselves
  const char* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const char* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  window->description_ = std::string("GLFW window, ") + (renderer ? renderer : "?") + ", OpenGL " + (version ? version : "?");
  window->Release();
  return window;
}

GlfwWindow::~GlfwWindow() {
  if (!window_) return;
  glfwMakeContextCurrent(window_);
  if (texture_) glDeleteTextures(1, &texture_);
  if (read_fbo_) glDeleteFramebuffers(1, &read_fbo_);
  glfwMakeContextCurrent(nullptr);
  glfwDestroyWindow(window_);
  glfwTerminate();
}

Status GlfwWindow::MakeCurrent() {
  glfwMakeContextCurrent(window_);
  if (glfwGetCurrentContext() != window_)
    return Status(StatusCode::kInternal, "the window's GL context could not be made current: " + LastGlfwError());
  return Status::Ok();
}

void GlfwWindow::Release() { glfwMakeContextCurrent(nullptr); }

void GlfwWindow::OnChar(GLFWwindow* window, unsigned int codepoint) {
  auto* self = static_cast<GlfwWindow*>(glfwGetWindowUserPointer(window));
  if (self && codepoint < 128) self->typed_ += static_cast<char>(codepoint);
}

// Enter is a key, not a character: the screens read it as '\n' (apply).
void GlfwWindow::OnKey(GLFWwindow* window, int key, int /*scancode*/, int action, int /*mods*/) {
  auto* self = static_cast<GlfwWindow*>(glfwGetWindowUserPointer(window));
  if (self && action == GLFW_PRESS && (key == GLFW_KEY_ENTER || key == GLFW_KEY_KP_ENTER)) self->typed_ += '\n';
}

void GlfwWindow::OnScroll(GLFWwindow* window, double /*dx*/, double dy) {
  auto* self = static_cast<GlfwWindow*>(glfwGetWindowUserPointer(window));
  if (self) self->wheel_ += static_cast<float>(dy);
}

void GlfwWindow::RequestClose() { glfwSetWindowShouldClose(window_, GLFW_TRUE); }

bool GlfwWindow::Poll(GuiInput* input) {
  glfwPollEvents();
  double x = -1.0, y = -1.0;
  glfwGetCursorPos(window_, &x, &y);
  input->mouse_x = static_cast<float>(x);
  input->mouse_y = static_cast<float>(y);
  input->mouse_down[0] = glfwGetMouseButton(window_, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS;
  input->mouse_down[1] = glfwGetMouseButton(window_, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS;
  input->mouse_down[2] = glfwGetMouseButton(window_, GLFW_MOUSE_BUTTON_MIDDLE) == GLFW_PRESS;
  input->keys += typed_;
  typed_.clear();
  input->wheel += wheel_;
  wheel_ = 0.0f;
  return !glfwWindowShouldClose(window_);
}

Status GlfwWindow::Present(const cv::Mat& frame, cv::Mat* shown) {
  VS_CHECK(frame.type() == CV_8UC3);
  VS_RETURN_IF_ERROR(MakeCurrent());
  int fb_width = 0, fb_height = 0;
  glfwGetFramebufferSize(window_, &fb_width, &fb_height);
  if (!texture_) glGenTextures(1, &texture_);
  if (!read_fbo_) glGenFramebuffers(1, &read_fbo_);
  glBindTexture(GL_TEXTURE_2D, texture_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  const cv::Mat continuous = frame.isContinuous() ? frame : frame.clone();
  if (texture_width_ != frame.cols || texture_height_ != frame.rows) {
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, frame.cols, frame.rows, 0, GL_BGR, GL_UNSIGNED_BYTE, continuous.data);
    texture_width_ = frame.cols;
    texture_height_ = frame.rows;
  } else {
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, frame.cols, frame.rows, GL_BGR, GL_UNSIGNED_BYTE, continuous.data);
  }
  glBindTexture(GL_TEXTURE_2D, 0);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, read_fbo_);
  glFramebufferTexture2D(GL_READ_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, texture_, 0);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
  // The frame's rows run top to bottom, the window's bottom to top.
  glBlitFramebuffer(0, 0, frame.cols, frame.rows, 0, fb_height, fb_width, 0, GL_COLOR_BUFFER_BIT, GL_LINEAR);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  if (shown) {
    cv::Mat rgba(fb_height, fb_width, CV_8UC4);
    glReadBuffer(GL_BACK);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, fb_width, fb_height, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data);
    cv::Mat flipped;
    cv::flip(rgba, flipped, 0);
    cv::cvtColor(flipped, *shown, cv::COLOR_RGBA2BGR);
  }
  glfwSwapBuffers(window_);
  const GLenum error = glGetError();
  Release();
  if (error != GL_NO_ERROR)
    return Status(StatusCode::kInternal, "OpenGL error " + std::to_string(error) + " while showing a frame");
  return Status::Ok();
}

}  // namespace viewsphere
