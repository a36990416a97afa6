// Where the object is in a session's model: written by the capture loop from
// guidance's object frame (SESSION/model/object.json), read by the dense,
// cleanup, mesh and measure steps. Plain data in model coordinates, so recon/
// never needs guidance/.
#pragma once

#include <limits>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "capture/status.h"

namespace viewsphere {

struct ObjectVolume {
  // Object centre, model coordinates.
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  // Columns: the object frame's x, y, z (z = up, away from the support) in
  // model coordinates; orthonormal, right-handed.
  Eigen::Matrix3d model_from_object = Eigen::Matrix3d::Identity();
  // Robust object radius, model units (guidance's radius quantile).
  double radius = 1.0;
  // The object's box in the object frame, model units, relative to `center`
  // (box_min < box_max on every axis). Dense and cleanup work inside it.
  Eigen::Vector3d box_min = Eigen::Vector3d::Constant(-1.0);
  Eigen::Vector3d box_max = Eigen::Vector3d::Constant(1.0);
  // Height of the support plane (table) along z relative to `center`, model
  // units, when known; NaN otherwise.
  double support_z = std::numeric_limits<double>::quiet_NaN();
  // Where the frame came from ("guidance", "synthetic-truth", "points"), for the record.
  std::string source = "guidance";

  // Model point -> object-frame coordinates (model units, relative to center) and back.
  Eigen::Vector3d ToObject(const Eigen::Vector3d& x_model) const {
    return model_from_object.transpose() * (x_model - center);
  }
  Eigen::Vector3d ToModel(const Eigen::Vector3d& x_object) const { return center + model_from_object * x_object; }
  // True when the model point lies inside the box grown by `margin` (a
  // fraction of the box size per side; 0 = the box itself).
  bool Contains(const Eigen::Vector3d& x_model, double margin = 0.0) const;
  Status Check() const;
};

// JSON file I/O. Read: kNotFound naming the file when missing, kCorrupt when
// it does not parse or fails Check(). Write is atomic (temp file + rename).
StatusOr<ObjectVolume> ReadObjectVolume(const std::string& path);
Status WriteObjectVolume(const std::string& path, const ObjectVolume& volume);

// The support plane (table) found by the cleanup, SESSION/dense/support_plane.json:
// n.x + d = 0 in model coordinates, unit n pointing toward the object.
Status WriteSupportPlane(const std::string& path, const Eigen::Vector4d& plane);
StatusOr<Eigen::Vector4d> ReadSupportPlane(const std::string& path);
// ObjectVolume::support_z of `plane`: minus the centre's height above it.
double SupportZFromPlane(const ObjectVolume& volume, const Eigen::Vector4d& plane);

}  // namespace viewsphere
