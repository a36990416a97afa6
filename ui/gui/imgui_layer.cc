#include "ui/gui/imgui_layer.h"

#include <filesystem>

#include <backends/imgui_impl_opengl3.h>

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <opencv2/imgproc.hpp>

#include "ui/gui/offscreen_target.h"

namespace viewsphere {
namespace {

constexpr char kScreenFont[] = "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf";

}  // namespace


StatusOr<std::unique_ptr<ImGuiLayer>> ImGuiLayer::Create(GlContext* context) {
  VS_CHECK(context != nullptr);
  std::unique_ptr<ImGuiLayer> layer(new ImGuiLayer());
  layer->target_ = std::make_unique<OffscreenTarget>();
  layer->gl_ = context;
  VS_RETURN_IF_ERROR(context->MakeCurrent());
  IMGUI_CHECKVERSION();
  layer->imgui_ = ImGui::CreateContext();
  ImGui::SetCurrentContext(layer->imgui_);
  ImGuiIO& io = ImGui::GetIO();
  io.IniFilename = nullptr;  // no imgui.ini beside the user's files
  io.LogFilename = nullptr;
  ImGui::StyleColorsDark();
  // The loop's words carry dashes, arrows and signs (—, →, ≥, ×) that ImGui's
  // built-in font (Latin-1 only) draws as '?': DejaVu Sans Mono has them
  // (package fonts-dejavu-core); without it the built-in font is used.
  static const ImWchar kRanges[] = {0x0020, 0x00FF, 0x2000, 0x206F, 0x2190, 0x21FF, 0x2200, 0x22FF, 0};
  if (std::filesystem::exists(kScreenFont))
    layer->screen_font_ = io.Fonts->AddFontFromFileTTF(kScreenFont, 14.0f, nullptr, kRanges) != nullptr;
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
    target_->Free();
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
  io.MouseWheel = input.wheel;
  ImGui_ImplOpenGL3_NewFrame();
  ImGui::NewFrame();
  return Status::Ok();
}

ImTextureID ImGuiLayer::Texture(const std::string& slot, const cv::Mat& image) {
  // Mono cameras (Mono8) and BGRA frames are shown as BGR.
  cv::Mat bgr = image;
  if (image.type() == CV_8UC1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  if (image.type() == CV_8UC4) cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  VS_CHECK_MSG(bgr.type() == CV_8UC3, "ImGuiLayer::Texture takes 8-bit grey, BGR or BGRA images");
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

ImTextureID ImGuiLayer::Texture(const std::string& slot) const {
  const auto it = textures_.find(slot);
  if (it == textures_.end() || !it->second.id) return nullptr;
  return reinterpret_cast<ImTextureID>(static_cast<intptr_t>(it->second.id));
}

StatusOr<cv::Mat> ImGuiLayer::EndFrameToImage() {
  ImGui::SetCurrentContext(imgui_);
  ImGui::Render();
  if (Status bound = target_->Bind(width_, height_, 1); !bound.ok()) {
    gl_->Release();
    return bound;
  }
  glClearColor(0.08f, 0.08f, 0.09f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  StatusOr<cv::Mat> image = target_->ReadBgr();
  gl_->Release();
  return image;
}

}  // namespace viewsphere
