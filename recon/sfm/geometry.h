// Multi-view geometry for the SfM engine on normalized (undistorted, x/z,
// y/z) image coordinates: calibrated two-view verification (essential
// matrix RANSAC), relative pose, two-view triangulation, absolute pose
// (PnP RANSAC), and the angles and errors the engine filters with.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "capture/geometry.h"
#include "capture/status.h"
#include "recon/sfm/features.h"

namespace viewsphere {

struct TwoViewOptions {
  // Largest epipolar (Sampson) error of an inlier, pixels.
  double max_error_px = 4.0;
  // Fewer inliers than this: the pair is not verified (COLMAP's min_num_inliers).
  int min_num_inliers = 15;
  // RANSAC confidence and iteration cap (the cap bounds the time spent on
  // pairs that do not overlap).
  double confidence = 0.999;
  int max_iterations = 500;

  Status Check() const;
};

struct TwoViewResult {
  bool verified = false;              // enough inliers of a calibrated geometry
  std::vector<FeatureMatch> inliers;  // subset of the matches
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  Rigid3d cam2_from_cam1;    // unit baseline; valid when verified
  int num_pose_inliers = 0;  // inliers in front of both cameras
};

// Essential-matrix RANSAC on `matches` between normalized points, with the
// pixel threshold converted by `focal_px`. Deterministic (OpenCV's RANSAC seeds itself).
TwoViewResult VerifyCalibratedPair(const std::vector<Eigen::Vector2d>& normalized1,
                                   const std::vector<Eigen::Vector2d>& normalized2,
                                   const std::vector<FeatureMatch>& matches, double focal_px,
                                   const TwoViewOptions& options);

// Fraction of `matches` a homography explains within `max_error_px` (near 1:
// planar scene or pure rotation, a poor pair to start a model from).
double HomographyInlierRatio(const std::vector<Eigen::Vector2d>& normalized1,
                             const std::vector<Eigen::Vector2d>& normalized2, const std::vector<FeatureMatch>& matches,
                             double focal_px, double max_error_px);

// Linear (DLT) triangulation of one point seen at normalized x1, x2 by two
// cameras; nullopt when degenerate.
std::optional<Eigen::Vector3d> TriangulatePoint(const Rigid3d& cam1_from_world, const Rigid3d& cam2_from_world,
                                                const Eigen::Vector2d& x1, const Eigen::Vector2d& x2);

// Angle (radians) between the rays from two camera centres to a point.
double TriangulationAngle(const Eigen::Vector3d& center1, const Eigen::Vector3d& center2, const Eigen::Vector3d& point);

struct AbsolutePoseOptions {
  // Largest reprojection error of an inlier, pixels.
  double max_error_px = 8.0;
  // RANSAC iterations and confidence.
  int max_iterations = 1000;
  double confidence = 0.9999;

  Status Check() const;
};

struct AbsolutePoseResult {
  bool found = false;
  Rigid3d cam_from_world;
  std::vector<int> inliers;  // indices into the correspondences
};

// PnP RANSAC (P3P) from 2D (normalized) - 3D correspondences, then refined
// on the inliers by Levenberg-Marquardt.
AbsolutePoseResult EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& normalized,
                                        const std::vector<Eigen::Vector3d>& points, double focal_px,
                                        const AbsolutePoseOptions& options);

}  // namespace viewsphere
