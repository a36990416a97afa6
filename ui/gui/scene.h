// What a figure draws, as plain data: coloured points, line segments and
// triangles in one world frame, and the look-at camera that views them. The
// screens and `viewsphere report` build Scenes from the session (figures.h);
// SceneRenderer draws them. Colours are RGB in [0, 1].
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "capture/geometry.h"
#include "capture/status.h"

namespace viewsphere {

struct Scene {
  std::vector<Eigen::Vector3f> point_positions;
  std::vector<Eigen::Vector3f> point_colors;
  float point_size_px = 2.0f;
  // Non-zero: the renderer may keep this scene's vertices on the GPU and
  // reuse them while the next scene it draws has the same key (a model
  // view that only moves its camera). Change the key with the content.
  uint64_t cache_key = 0;
  // Two entries per segment.
  std::vector<Eigen::Vector3f> line_positions;
  std::vector<Eigen::Vector3f> line_colors;
  // Three entries per triangle, a colour per vertex.
  std::vector<Eigen::Vector3f> triangle_positions;
  std::vector<Eigen::Vector3f> triangle_colors;

  void AddPoint(const Eigen::Vector3d& x, const Eigen::Vector3f& color);
  void AddLine(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3f& color);
  void AddTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                   const Eigen::Vector3f& color);
  // The wire frustum of a camera: its centre joined to the corners of an image
  // rectangle `depth` in front of it (aspect `width_over_height`, field of view
  // from `focal_over_height`), the top edge marked by a small triangle.
  void AddFrustum(const Rigid3d& cam_from_world, double depth, double width_over_height, double focal_over_height,
                  const Eigen::Vector3f& color);
  bool empty() const { return point_positions.empty() && line_positions.empty() && triangle_positions.empty(); }
  // Box of every position; empty box when the scene is empty.
  Eigen::AlignedBox3d Bounds() const;
};

// A pinhole camera at `eye` looking at `target` with image-up near `up`,
// square pixels, principal point at the image centre; projections follow
// COLMAP's convention (pixel (col, row) covers [col, col + 1) x [row, row + 1),
// origin top-left), as SceneRenderer draws.
struct ViewCamera {
  Eigen::Vector3d eye = Eigen::Vector3d(3.0, 0.0, 1.0);
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  double vertical_fov_deg = 35.0;  // (1, 170)
  int width = 960;                 // pixels, [16, 8192]
  int height = 720;
  Status Check() const;

  Rigid3d CamFromWorld() const { return LookAt(eye, target, up); }
  double FocalPx() const;
  // Pixel coordinates of `x`; nullopt behind the camera.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& x) const;

  // A camera on the sphere around `center` that sees a ball of `radius`
  // whole: direction from `center` by azimuth (counter-clockwise from the
  // frame's x toward y) and elevation above the frame's xy plane, the frame's
  // axes given as the columns of `world_from_frame` (z = up).
  static ViewCamera Orbit(const Eigen::Vector3d& center, double radius, const Eigen::Matrix3d& world_from_frame,
                          double azimuth_deg, double elevation_deg, int width, int height,
                          double vertical_fov_deg = 35.0);
};

}  // namespace viewsphere
