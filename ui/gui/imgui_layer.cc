#include "ui/gui/imgui_layer.h"

#include <backends/imgui_impl_opengl3.h>

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <opencv2/imgproc.hpp>

namespace viewsphere {

StatusOr<std::unique_ptr<ImGuiLayer>> ImGuiLayer::Create(GlContext* context) {
  VS_CHECK(context != nullptr);
  std::unique_ptr<ImGuiLayer> layer(new ImGuiLayer());
  layer->gl_ = context;
  VS_RETURN_IF_ERROR(context->MakeCurrent());
  IMGUI_CHECKVERSION();
  layer->imgui_ = ImGui::CreateContext();
  ImGui::SetCurrentContext(layer->imgui_);
  ImGuiIO& io = ImGui::GetIO();
  io.IniFilename = nullptr;  // no imgui.ini beside the user's files
  io.LogFilename = nullptr;
  ImGui::StyleColorsDark();
  layer->backend_ = ImGui_ImplOpenGL3_Init("#version 330");
  context->Release();
  if (!layer->backend_)
    return Status(StatusCode::kUnavailable, "Dear ImGui's OpenGL 3 renderer could not start in this GL context");
  return layer;
}

ImGuiLayer::~ImGuiLayer() {
  if (!imgui_) return;
  if (gl_->MakeCurrent().ok()) {
    for (auto& [slot, texture] : textures_) glDeleteTextures(1, &texture.id);
    if (fbo_) glDeleteFramebuffers(1, &fbo_);
    if (color_) glDeleteRenderbuffers(1, &color_);
    ImGui::SetCurrentContext(imgui_);
    if (backend_) ImGui_ImplOpenGL3_Shutdown();
    gl_->Release();
  }
  ImGui::DestroyContext(imgui_);
}

Status ImGuiLayer::BeginFrame(int width, int height, const GuiInput& input) {
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    return Status(StatusCode::kInvalidArgument, "a screen must be 16 to 8192 pixels a side");
  VS_RETURN_IF_ERROR(gl_->MakeCurrent());
  ImGui::SetCurrentContext(imgui_);
  width_ = width;
  height_ = height;
  ImGuiIO& io = ImGui::GetIO();
  io.DisplaySize = ImVec2(static_cast<float>(width), static_cast<float>(height));
  io.DeltaTime = static_cast<float>(input.dt_s > 0 ? input.dt_s : 1.0 / 30.0);
  io.MousePos = input.mouse_x < 0 || input.mouse_y < 0 ? ImVec2(-FLT_MAX, -FLT_MAX)
                                                       : ImVec2(input.mouse_x, input.mouse_y);
  for (int b = 0; b < 3; ++b) io.MouseDown[b] = input.mouse_down[b];
  ImGui_ImplOpenGL3_NewFrame();
  ImGui::NewFrame();
  return Status::Ok();
}

ImTextureID ImGuiLayer::Texture(const std::string& slot, const cv::Mat& bgr) {
  VS_CHECK(bgr.type() == CV_8UC3);
  SlotTexture& texture = textures_[slot];
  if (!texture.id) glGenTextures(1, &texture.id);
  glBindTexture(GL_TEXTURE_2D, texture.id);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  const cv::Mat continuous = bgr.isContinuous() ? bgr : bgr.clone();
  if (texture.width != bgr.cols || texture.height != bgr.rows) {
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, bgr.cols, bgr.rows, 0, GL_BGR, GL_UNSIGNED_BYTE, continuous.data);
    texture.width = bgr.cols;
    texture.height = bgr.rows;
  } else {
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, bgr.cols, bgr.rows, GL_BGR, GL_UNSIGNED_BYTE, continuous.data);
  }
  glBindTexture(GL_TEXTURE_2D, 0);
  return reinterpret_cast<ImTextureID>(static_cast<intptr_t>(texture.id));
}

StatusOr<cv::Mat> ImGuiLayer::EndFrameToImage() {
  ImGui::SetCurrentContext(imgui_);
  ImGui::Render();
  if (fb_width_ != width_ || fb_height_ != height_) {
    if (fbo_) glDeleteFramebuffers(1, &fbo_);
    if (color_) glDeleteRenderbuffers(1, &color_);
    glGenRenderbuffers(1, &color_);
    glBindRenderbuffer(GL_RENDERBUFFER, color_);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width_, height_);
    glGenFramebuffers(1, &fbo_);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color_);
    glBindRenderbuffer(GL_RENDERBUFFER, 0);
    fb_width_ = width_;
    fb_height_ = height_;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, width_, height_);
  glClearColor(0.08f, 0.08f, 0.09f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  cv::Mat rgba(height_, width_, CV_8UC4);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  const GLenum error = glGetError();
  gl_->Release();
  if (error != GL_NO_ERROR)
    return Status(StatusCode::kInternal, "OpenGL error " + std::to_string(error) + " while drawing a screen");
  cv::Mat flipped, bgr;
  cv::flip(rgba, flipped, 0);
  cv::cvtColor(flipped, bgr, cv::COLOR_RGBA2BGR);
  return bgr;
}

}  // namespace viewsphere
