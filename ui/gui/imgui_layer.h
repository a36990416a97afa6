// Dear ImGui on a GlContext: one ImGui context and its OpenGL 3 renderer.
// A frame's input is plain data (GuiInput), so scripts and tests drive the
// screens exactly as a person does; a frame is drawn into an offscreen
// framebuffer and read back (headless), the window's backend will present it.
// One layer per thread at a time (ImGui's current context is global).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <imgui.h>
#include <opencv2/core.hpp>

#include "capture/gl_context.h"
#include "capture/status.h"

namespace viewsphere {

class OffscreenTarget;

// One frame's input.
struct GuiInput {
  // Mouse position, pixels from the top-left corner; negative = outside.
  float mouse_x = -1.0f;
  float mouse_y = -1.0f;
  // Left, right, middle button held during this frame.
  bool mouse_down[3] = {false, false, false};
  // Mouse wheel turned during this frame (notches, positive away from the person).
  float wheel = 0.0f;
  // Characters typed during this frame (the screens' shortcuts).
  std::string keys;
  // Seconds since the previous frame.
  double dt_s = 1.0 / 30.0;
};

class ImGuiLayer {
 public:
  // Creates the ImGui context and its OpenGL 3 renderer in `context` (not
  // owned; must outlive the layer).
  static StatusOr<std::unique_ptr<ImGuiLayer>> Create(GlContext* context);
  ~ImGuiLayer();
  ImGuiLayer(const ImGuiLayer&) = delete;
  ImGuiLayer& operator=(const ImGuiLayer&) = delete;

  // Starts a frame of `width` x `height` pixels with `input`; the context is
  // current until EndFrameToImage.
  Status BeginFrame(int width, int height, const GuiInput& input);
  // Draws the frame offscreen; BGR image of the frame's size.
  StatusOr<cv::Mat> EndFrameToImage();

  // A texture holding `image` (8-bit grey, BGR or BGRA) for ImGui::Image /
  // draw lists during this frame; a slot's texture is reused and refilled.
  ImTextureID Texture(const std::string& slot, const cv::Mat& image);
  // Whether the screens' font (DejaVu Sans Mono, with dashes, arrows and math
  // signs) was loaded; false: ImGui's built-in Latin-1 font.
  bool has_screen_font() const { return screen_font_; }
  // The slot's texture as last filled (nullptr when it never was).
  ImTextureID Texture(const std::string& slot) const;

 private:
  ImGuiLayer() = default;
  GlContext* gl_ = nullptr;
  ImGuiContext* imgui_ = nullptr;
  bool backend_ = false;
  bool screen_font_ = false;
  int width_ = 0, height_ = 0;
  std::unique_ptr<OffscreenTarget> target_;
  struct SlotTexture {
    unsigned id = 0;
    int width = 0, height = 0;
  };
  std::map<std::string, SlotTexture> textures_;
};

}  // namespace viewsphere
