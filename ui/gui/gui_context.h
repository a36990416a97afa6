// What every screen draws with: a GL context (headless or a window's), the
// scene renderer and the ImGui layer on it, destroyed in the right order.
#pragma once

#include <memory>

#include "capture/gl_context.h"
#include "ui/gui/imgui_layer.h"
#include "ui/gui/scene_renderer.h"

namespace viewsphere {

struct GuiContext {
  std::unique_ptr<GlContext> gl;
  std::unique_ptr<SceneRenderer> renderer;
  std::unique_ptr<ImGuiLayer> layer;
  // The renderer and the layer draw in `gl`: they go first.
  ~GuiContext() {
    layer.reset();
    renderer.reset();
  }
};

inline StatusOr<std::unique_ptr<GuiContext>> MakeGuiContext(StatusOr<std::unique_ptr<GlContext>> gl) {
  VS_RETURN_IF_ERROR(gl.status());
  auto gui = std::make_unique<GuiContext>();
  gui->gl = std::move(*gl);
  StatusOr<std::unique_ptr<SceneRenderer>> renderer = SceneRenderer::Create(gui->gl.get());
  VS_RETURN_IF_ERROR(renderer.status());
  gui->renderer = std::move(*renderer);
  StatusOr<std::unique_ptr<ImGuiLayer>> layer = ImGuiLayer::Create(gui->gl.get());
  VS_RETURN_IF_ERROR(layer.status());
  gui->layer = std::move(*layer);
  return gui;
}

}  // namespace viewsphere
