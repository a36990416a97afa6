// A plain snapshot of a sparse reconstruction as guidance sees it: registered
// cameras and triangulated points in SfM's arbitrary gauge (unknown scale,
// rotation and translation). Filled by recon/ from a COLMAP model, or by the
// simulated operator in tests and benchmarks; guidance never sees a world frame.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "capture/geometry.h"

namespace viewsphere {

using image_id_t = uint32_t;
inline constexpr image_id_t kInvalidImageId = std::numeric_limits<image_id_t>::max();

struct CameraPose {
  image_id_t image_id = kInvalidImageId;
  Rigid3d cam_from_world;  // "world" is the SfM gauge
  bool registered = true;  // false: shot taken but not (or no longer) in the model
};

struct ScenePoint {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // SfM gauge
  std::vector<image_id_t> track;                  // registered images observing it
  double triangulation_angle_deg = 0.0;           // largest angle between two of its rays
  double reprojection_error_px = 0.0;             // mean over the track (0 when unknown)
};

// Cameras are in capture order: the first registered camera is "the first shot"
// that fixes the object frame's x-axis.
struct ReconstructionView {
  std::vector<CameraPose> cameras;
  std::vector<ScenePoint> points;

  // The camera with `image_id`, or nullptr.
  const CameraPose* FindCamera(image_id_t image_id) const {
    for (const CameraPose& camera : cameras)
      if (camera.image_id == image_id) return &camera;
    return nullptr;
  }
  int NumRegistered() const {
    int n = 0;
    for (const CameraPose& camera : cameras) n += camera.registered ? 1 : 0;
    return n;
  }
};

}  // namespace viewsphere
