// The window's tests draw headless: one EGL context with a scene renderer and
// an ImGui layer, made once per test suite.
#pragma once

#include <memory>

#include "ui/gui/gui_context.h"

namespace viewsphere {

using HeadlessGui = GuiContext;

inline StatusOr<std::unique_ptr<GuiContext>> MakeHeadlessGui() { return MakeGuiContext(CreateHeadlessGlContext()); }

}  // namespace viewsphere
