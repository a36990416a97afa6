// Projection of model points into a hull view, shared by the visual hull, the
// photo hull and the plausible points: the engine's camera models (with
// distortion), COLMAP's pixel convention (pixel (c, r) covers [c, c + 1) x
// [r, r + 1)).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/camera.h"

namespace viewsphere {
struct HullView;
}

namespace viewsphere {

class HullCamera {
 public:
  // kInvalidArgument (from CheckSfmCamera) for a camera the engine cannot project.
  static StatusOr<HullCamera> Make(const CameraIntrinsics& camera, const Rigid3d& cam_from_world);

  // Pixel position and camera z of a model point; false behind the camera.
  bool Project(const Eigen::Vector3d& x_model, Eigen::Vector2d* pixel, double* depth) const;
  // Camera z of a model point (negative behind the camera).
  double Depth(const Eigen::Vector3d& x_model) const { return rotation_.row(2).dot(x_model) + translation_.z(); }
  // The camera's centre in model coordinates.
  Eigen::Vector3d Center() const { return -rotation_.transpose() * translation_; }
  int width() const { return width_; }
  int height() const { return height_; }
  double mean_focal() const { return mean_focal_; }

 private:
  SfmCameraModel model_ = SfmCameraModel::kPinhole;
  std::vector<double> params_;
  Eigen::Matrix3d rotation_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation_ = Eigen::Vector3d::Zero();
  int width_ = 0, height_ = 0;
  double mean_focal_ = 1.0;
};

// The cameras of views whose colours are compared (photo hull, plausible
// points): kInvalidArgument naming the view when its image is not CV_8UC3 or
// its mask not CV_8UC1 of the camera's size, or the camera cannot project;
// for no views at all.
StatusOr<std::vector<HullCamera>> ColorViewCameras(const std::vector<HullView>& views);

inline StatusOr<HullCamera> HullCamera::Make(const CameraIntrinsics& camera, const Rigid3d& cam_from_world) {
  VS_RETURN_IF_ERROR(CheckSfmCamera(camera));
  HullCamera out;
  out.model_ = *SfmCameraModelFromName(camera.model);
  out.params_ = camera.params;
  out.rotation_ = cam_from_world.rotation.toRotationMatrix();
  out.translation_ = cam_from_world.translation;
  out.width_ = camera.width;
  out.height_ = camera.height;
  out.mean_focal_ = SfmMeanFocal(camera);
  return out;
}

inline bool HullCamera::Project(const Eigen::Vector3d& x_model, Eigen::Vector2d* pixel, double* depth) const {
  constexpr double kMinDepth = 1e-9;
  const Eigen::Vector3d x = rotation_ * x_model + translation_;
  if (x.z() <= kMinDepth) return false;
  *pixel = SfmProject(model_, params_, Eigen::Vector2d(x.x() / x.z(), x.y() / x.z()));
  *depth = x.z();
  return true;
}

}  // namespace viewsphere
