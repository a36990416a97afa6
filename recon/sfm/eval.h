// Pose accuracy of a reconstruction against reference poses: similarity
// (Umeyama) alignment of the camera centres, then per-image rotation and
// position errors. Readers for the reference poses of the datasets the
// tests and benchmarks use (Middlebury *_par.txt, 3DGS cameras.json).
#pragma once

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "capture/geometry.h"
#include "capture/status.h"
#include "recon/sfm/colmap_model.h"

namespace viewsphere {

// x_reference = scale * rotation * x + translation.
struct Similarity3d {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d Apply(const Eigen::Vector3d& x) const { return scale * (rotation * x) + translation; }
};

struct PoseErrors {
  int num_compared = 0;                        // images in both
  std::map<std::string, double> rotation_deg;  // per image name
  std::map<std::string, double> position;      // per image, reference units
  double median_rotation_deg = 0.0;
  double max_rotation_deg = 0.0;
  double median_position = 0.0;
  Similarity3d alignment;  // estimate -> reference
};

// Compares estimated poses with reference poses (both cam_from_world, keyed by
// image name). kInvalidArgument when fewer than 3 images are in both.
StatusOr<PoseErrors> ComparePoses(const std::map<std::string, Rigid3d>& estimated,
                                  const std::map<std::string, Rigid3d>& reference);
// The registered poses of a model keyed by image name.
std::map<std::string, Rigid3d> ModelPoses(const SparseModel& model);

// One camera of a Middlebury *_par.txt: K and the pose (P = K [R | t]).
struct MiddleburyCamera {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Rigid3d cam_from_world;
};
// kNotFound / kCorrupt (naming the line) for bad files.
StatusOr<std::map<std::string, MiddleburyCamera>> ReadMiddleburyCameras(const std::string& path);

// Poses of a 3D Gaussian Splatting cameras.json (img_name, position = camera
// centre, rotation = camera-to-world), keyed by img_name + `extension`.
StatusOr<std::map<std::string, Rigid3d>> ReadSplatCameras(const std::string& path, const std::string& extension);

}  // namespace viewsphere
