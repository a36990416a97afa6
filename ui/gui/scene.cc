#include "ui/gui/scene.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;

}  // namespace

void Scene::AddPoint(const Eigen::Vector3d& x, const Eigen::Vector3f& color) {
  point_positions.push_back(x.cast<float>());
  point_colors.push_back(color);
}

void Scene::AddLine(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3f& color) {
  line_positions.push_back(a.cast<float>());
  line_positions.push_back(b.cast<float>());
  line_colors.push_back(color);
  line_colors.push_back(color);
}

void Scene::AddTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                        const Eigen::Vector3f& color) {
  for (const Eigen::Vector3d* x : {&a, &b, &c}) {
    triangle_positions.push_back(x->cast<float>());
    triangle_colors.push_back(color);
  }
}

void Scene::AddFrustum(const Rigid3d& cam_from_world, double depth, double width_over_height,
                       double focal_over_height, const Eigen::Vector3f& color) {
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d center = CameraCenter(cam_from_world);
  const double half_h = 0.5 * depth / focal_over_height;
  const double half_w = half_h * width_over_height;
  // Camera frame: x right, y down, z forward.
  const Eigen::Vector3d corners[4] = {world_from_cam * Eigen::Vector3d(-half_w, -half_h, depth),
                                      world_from_cam * Eigen::Vector3d(half_w, -half_h, depth),
                                      world_from_cam * Eigen::Vector3d(half_w, half_h, depth),
                                      world_from_cam * Eigen::Vector3d(-half_w, half_h, depth)};
  for (int i = 0; i < 4; ++i) {
    AddLine(center, corners[i], color);
    AddLine(corners[i], corners[(i + 1) % 4], color);
  }
  // Image-up marker: a triangle above the top edge.
  const Eigen::Vector3d apex = world_from_cam * Eigen::Vector3d(0.0, -1.6 * half_h, depth);
  AddLine(corners[0], apex, color);
  AddLine(apex, corners[1], color);
}

Eigen::AlignedBox3d Scene::Bounds() const {
  Eigen::AlignedBox3d box;
  for (const auto* positions : {&point_positions, &line_positions, &triangle_positions})
    for (const Eigen::Vector3f& x : *positions) box.extend(x.cast<double>());
  return box;
}

Status ViewCamera::Check() const {
  if (!eye.allFinite() || !target.allFinite() || !up.allFinite())
    return Status(StatusCode::kInvalidArgument, "view camera: eye, target and up must be finite");
  if ((target - eye).norm() <= 0.0)
    return Status(StatusCode::kInvalidArgument, "view camera: eye and target must differ");
  if (!(vertical_fov_deg > 1.0 && vertical_fov_deg < 170.0))
    return Status(StatusCode::kInvalidArgument, "view camera: vertical field of view must be in (1, 170) degrees");
  if (width < 16 || height < 16 || width > 8192 || height > 8192)
    return Status(StatusCode::kInvalidArgument, "view camera: image sides must be in [16, 8192] pixels, not " +
                                                    std::to_string(width) + "x" + std::to_string(height));
  return Status::Ok();
}

double ViewCamera::FocalPx() const { return 0.5 * height / std::tan(0.5 * vertical_fov_deg * kPi / 180.0); }

std::optional<Eigen::Vector2d> ViewCamera::Project(const Eigen::Vector3d& x) const {
  const Eigen::Vector3d x_cam = CamFromWorld() * x;
  if (x_cam.z() <= 1e-12) return std::nullopt;
  const double f = FocalPx();
  return Eigen::Vector2d(f * x_cam.x() / x_cam.z() + 0.5 * width, f * x_cam.y() / x_cam.z() + 0.5 * height);
}

ViewCamera ViewCamera::Orbit(const Eigen::Vector3d& center, double radius, const Eigen::Matrix3d& world_from_frame,
                             double azimuth_deg, double elevation_deg, int width, int height,
                             double vertical_fov_deg) {
  ViewCamera camera;
  camera.width = width;
  camera.height = height;
  camera.vertical_fov_deg = vertical_fov_deg;
  const double az = azimuth_deg * kPi / 180.0, el = elevation_deg * kPi / 180.0;
  const Eigen::Vector3d direction_frame(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  // Distance at which the ball fits the smaller field of view with a margin.
  const double half_fov = 0.5 * vertical_fov_deg * kPi / 180.0;
  const double half_fov_x = std::atan(std::tan(half_fov) * width / std::max(1, height));
  const double distance = 1.1 * std::max(radius, 1e-9) / std::sin(std::min(half_fov, half_fov_x));
  camera.target = center;
  camera.eye = center + world_from_frame * direction_frame * distance;
  camera.up = world_from_frame.col(2);
  // Looking straight down the up axis: the frame's y is up in the image.
  if (std::abs(std::sin(el)) > 0.999) camera.up = world_from_frame.col(1);
  return camera;
}

}  // namespace viewsphere
