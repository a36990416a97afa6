// Views of analytic objects for the hull's tests and benchmark: a pinhole
// camera looking at the origin whose mask marks every pixel whose centre ray
// hits the object, so the true hull of the masks is known.
#pragma once

#include <cmath>
#include <functional>
#include <string>

#include "capture/geometry.h"
#include "recon/hull/visual_hull.h"

namespace viewsphere::hull_test {

// Whether the ray from `origin` along `direction` (not normalised, t > 0) hits the object.
using Intersects = std::function<bool(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction)>;

inline bool HitsUnitSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  // |o + t d|^2 = 1 with t > 0.
  const double a = d.squaredNorm(), b = 2.0 * o.dot(d), c = o.squaredNorm() - 1.0;
  const double disc = b * b - 4 * a * c;
  return disc >= 0 && (-b + std::sqrt(disc)) > 0;
}

// A `width` x `height` PINHOLE view (focal `focal`, principal point at the
// centre) at `eye`, z up, looking at the origin; its mask is `object`'s.
inline HullView AnalyticView(const std::string& name, const Eigen::Vector3d& eye, int width, int height, double focal,
                             const Intersects& object) {
  HullView view;
  view.name = name;
  view.camera.model = "PINHOLE";
  view.camera.width = width;
  view.camera.height = height;
  view.camera.params = {focal, focal, 0.5 * width, 0.5 * height};
  view.cam_from_world = LookAt(eye, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
  view.mask = cv::Mat(height, width, CV_8UC1, cv::Scalar(0));
  const Eigen::Matrix3d world_from_cam = view.cam_from_world.rotation.conjugate().toRotationMatrix();
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const Eigen::Vector3d ray((c + 0.5 - 0.5 * width) / focal, (r + 0.5 - 0.5 * height) / focal, 1.0);
      if (object(eye, world_from_cam * ray)) view.mask.at<uint8_t>(r, c) = 255;
    }
  return view;
}

}  // namespace viewsphere::hull_test
