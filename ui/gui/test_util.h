// The window's tests draw headless: one EGL context, a scene renderer and an
// ImGui layer on it, made once per test suite.
#pragma once

#include <memory>

#include "capture/gl_context.h"
#include "ui/gui/imgui_layer.h"
#include "ui/gui/scene_renderer.h"

namespace viewsphere {

struct HeadlessGui {
  std::unique_ptr<GlContext> context;
  std::unique_ptr<SceneRenderer> renderer;
  std::unique_ptr<ImGuiLayer> layer;
};

// The renderer's and layer's destruction order is the reverse of their creation.
inline StatusOr<std::unique_ptr<HeadlessGui>> MakeHeadlessGui() {
  auto gui = std::make_unique<HeadlessGui>();
  StatusOr<std::unique_ptr<GlContext>> context = CreateHeadlessGlContext();
  VS_RETURN_IF_ERROR(context.status());
  gui->context = std::move(*context);
  StatusOr<std::unique_ptr<SceneRenderer>> renderer = SceneRenderer::Create(gui->context.get());
  VS_RETURN_IF_ERROR(renderer.status());
  gui->renderer = std::move(*renderer);
  StatusOr<std::unique_ptr<ImGuiLayer>> layer = ImGuiLayer::Create(gui->context.get());
  VS_RETURN_IF_ERROR(layer.status());
  gui->layer = std::move(*layer);
  return gui;
}

}  // namespace viewsphere
