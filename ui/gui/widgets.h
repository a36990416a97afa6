// Small helpers the screens share for placing and labelling what they draw
// with Dear ImGui: Eigen <-> ImGui points and boxes, the box of the last
// widget, numbers with a fixed count of digits.
#pragma once

#include <cstdio>
#include <string>

#include <Eigen/Geometry>
#include <imgui.h>

namespace viewsphere {

inline ImVec2 ToIm(const Eigen::Vector2d& p) { return ImVec2(static_cast<float>(p.x()), static_cast<float>(p.y())); }

inline Eigen::AlignedBox2d Box(double x0, double y0, double x1, double y1) {
  return Eigen::AlignedBox2d(Eigen::Vector2d(x0, y0), Eigen::Vector2d(x1, y1));
}

// Where the last ImGui item was drawn (pixels, top-left origin).
inline Eigen::AlignedBox2d LastItemBox() {
  const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
  return Box(a.x, a.y, b.x, b.y);
}

// "3.14" for Fixed(3.14159, 2).
inline std::string Fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  return buffer;
}

}  // namespace viewsphere
