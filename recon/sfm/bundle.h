// Bundle adjustment of a SparseModel in process (Ceres): reprojection error
// of every observation of the chosen points through the camera model, over
// the chosen poses and points, with the rest held constant.
#pragma once

#include <set>

#include "capture/status.h"
#include "recon/sfm/colmap_model.h"

namespace viewsphere {

struct BundleAdjustmentOptions {
  // Levenberg-Marquardt iterations at most.
  int max_iterations = 50;
  // Soft-L1 loss scale in pixels (robust to the outliers of a fresh
  // registration); <= 0: plain least squares.
  double loss_scale_px = 1.0;
  // Refine the camera intrinsics too (only when they were not given).
  bool refine_intrinsics = false;
  // Solver threads.
  int num_threads = 2;
  // Stop when the cost changes by less than this fraction.
  double function_tolerance = 1e-6;

  Status Check() const;
};

// Which parameters move. Points observed by no variable image stay fixed.
struct BundleAdjustmentConfig {
  std::set<image_id_t> variable_images;    // poses that move
  std::set<point3D_id_t> variable_points;  // empty with all_points: every point
  bool all_points = false;
  // The gauge: this image's pose stays fixed (when variable) ...
  image_id_t fixed_pose_image = 0;
  bool has_fixed_pose_image = false;
  // ... and this one's translation keeps its largest coordinate, fixing the scale.
  image_id_t fixed_scale_image = 0;
  bool has_fixed_scale_image = false;
  // Poses that never move, even among variable_images (known cameras: only
  // their points are adjusted); they are not written back, so they stay bit-identical.
  std::set<image_id_t> constant_poses;
  // Cameras whose intrinsics never move, even with refine_intrinsics (known cameras).
  std::set<camera_id_t> constant_cameras;
};

struct BundleAdjustmentSummary {
  int num_residuals = 0;  // observations used
  int num_variable_images = 0;
  int num_variable_points = 0;
  double initial_rms_px = 0.0;
  double final_rms_px = 0.0;
  int iterations = 0;
  double seconds = 0.0;
  bool usable = false;  // Ceres ended with a usable solution (converged or out of iterations)
};

// Adjusts `model` in place. kInternal when Ceres fails (the model keeps its values).
StatusOr<BundleAdjustmentSummary> AdjustBundle(SparseModel* model, const BundleAdjustmentConfig& config,
                                               const BundleAdjustmentOptions& options);

// Reprojection error (pixels) of a point in an image; +inf behind the camera.
double ReprojectionErrorPx(const ModelCamera& camera, const ModelImage& image, const Eigen::Vector3d& xyz,
                           const Eigen::Vector2d& observed);

}  // namespace viewsphere
