// Views of analytic objects for the hull's tests and benchmark: a pinhole
// camera looking at the origin whose mask marks every pixel whose centre ray
// hits the object, so the true hull of the masks is known.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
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
// centre) at `eye`, z up, looking at the origin, with an empty mask.
inline HullView PinholeViewAt(const std::string& name, const Eigen::Vector3d& eye, int width, int height, double focal) {
  HullView view;
  view.name = name;
  view.camera.model = "PINHOLE";
  view.camera.width = width;
  view.camera.height = height;
  view.camera.params = {focal, focal, 0.5 * width, 0.5 * height};
  view.cam_from_world = LookAt(eye, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
  view.mask = cv::Mat(height, width, CV_8UC1, cv::Scalar(0));
  return view;
}

// PinholeViewAt whose mask is `object`'s.
inline HullView AnalyticView(const std::string& name, const Eigen::Vector3d& eye, int width, int height, double focal,
                             const Intersects& object) {
  HullView view = PinholeViewAt(name, eye, width, height, focal);
  const Eigen::Matrix3d world_from_cam = view.cam_from_world.rotation.conjugate().toRotationMatrix();
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const Eigen::Vector3d ray((c + 0.5 - 0.5 * width) / focal, (r + 0.5 - 0.5 * height) / focal, 1.0);
      if (object(eye, world_from_cam * ray)) view.mask.at<uint8_t>(r, c) = 255;
    }
  return view;
}

// The first hit of the ray from `origin` along `direction` (t > 0, in units
// of `direction`), or a negative value for none.
using FirstHit = std::function<double(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction)>;
// The object's colour (BGR, 0..255) at a point of its surface.
using SurfaceColor = std::function<cv::Vec3b(const Eigen::Vector3d& x)>;

// Entry and exit of a ray through the axis-aligned box [lo, hi] (slabs);
// false when it misses.
inline bool RayBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo,
                   const Eigen::Vector3d& hi, double* t0, double* t1) {
  double enter = -std::numeric_limits<double>::infinity(), leave = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    if (std::abs(d[axis]) < 1e-15) {
      if (o[axis] < lo[axis] || o[axis] > hi[axis]) return false;
      continue;
    }
    double a = (lo[axis] - o[axis]) / d[axis], b = (hi[axis] - o[axis]) / d[axis];
    if (a > b) std::swap(a, b);
    enter = std::max(enter, a), leave = std::min(leave, b);
  }
  if (enter > leave) return false;
  *t0 = enter, *t1 = leave;
  return true;
}

// Like AnalyticView, and its image is the object's colour where the pixel
// centre's ray hits it, `background` elsewhere.
inline HullView TexturedAnalyticView(const std::string& name, const Eigen::Vector3d& eye, int width, int height,
                                     double focal, const FirstHit& hit, const SurfaceColor& color,
                                     const cv::Vec3b& background) {
  HullView view = PinholeViewAt(name, eye, width, height, focal);
  view.image = cv::Mat(height, width, CV_8UC3, cv::Scalar(background[0], background[1], background[2]));
  const Eigen::Matrix3d world_from_cam = view.cam_from_world.rotation.conjugate().toRotationMatrix();
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const Eigen::Vector3d ray = world_from_cam * Eigen::Vector3d((c + 0.5 - 0.5 * width) / focal,
                                                                   (r + 0.5 - 0.5 * height) / focal, 1.0);
      const double t = hit(eye, ray);
      if (t <= 0.0) continue;
      view.mask.at<uint8_t>(r, c) = 255;
      view.image.at<cv::Vec3b>(r, c) = color(eye + t * ray);
    }
  return view;
}

}  // namespace viewsphere::hull_test
