// Plausible points (seed 000): fill the holes of a dense cloud with random
// points in the hull's shell that the shots agree on.
//
//   StatusOr<PlausiblePoints> filled = FillPlausiblePoints(grid, views, depth_maps, fused, PlausiblePointsOptions());
//
// Candidates are drawn at random (seeded) in the shell of the hull (the
// occupied cells within `shell_cells` of its surface) where no dense point
// lies within `hole_radius_cells`. A candidate's colour list holds the pixel
// it projects to in every view that sees it: in the image, and not hidden,
// by the view's dense depth map where that has a depth there (the point is
// hidden when it lies behind it by more than `depth_tolerance_cells`), else
// by the hull (the ray to the camera, once out of the hull, enters it again).
// A view agrees when its colour is within `max_color_distance` of the list's
// median on every channel (a background pixel never agrees); the
// plausibility is agreeing views / visible views, and a candidate is kept
// when it and the agreeing views are high enough. Optional seeded jitter
// moves a kept point where its plausibility (then its colour spread) gets
// better. The kept points, coloured by their agreeing views, normals from
// their neighbours (Open3D) turned toward those views, are merged with the
// dense cloud on a voxel grid (Open3D's VoxelDownSample). See docs/hull.md.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/hull/visual_hull.h"

namespace open3d::geometry {
class PointCloud;
}

namespace viewsphere {

// A view's dense depth map (recon/dense: camera z per pixel, 0 = none) in the
// camera it was computed with (the dense workspace's undistorted pinhole).
struct HullDepthMap {
  CameraIntrinsics camera;
  Rigid3d cam_from_world;
  cv::Mat depth;  // CV_32FC1, camera.height x camera.width
};

struct PlausiblePointsOptions {
  // Layers of occupied cells under the hull's surface where candidates are drawn.
  int shell_cells = 3;
  // A candidate fills a hole when no dense point lies within this many finest
  // cells: more than the shell is deep, or the shell under a dense surface
  // would count as a hole.
  double hole_radius_cells = 4.0;
  // Candidates drawn uniformly in each shell cell of a hole.
  int candidates_per_cell = 4;
  // A view agrees when its colour is within this (8-bit, every channel) of the median of the visible views'.
  double max_color_distance = 24.0;
  // Agreeing views a point needs (and so visible views).
  int min_views = 4;
  // Agreeing views / visible views a point needs.
  double min_plausibility = 0.75;
  // A depth map hides a point behind its depth by more than this many finest cells.
  double depth_tolerance_cells = 1.0;
  // Jitter rounds over the kept points (0 = none): each moves a point by a
  // seeded Gaussian step of `jitter_cells` cells and keeps the move when it is
  // more plausible (or as plausible with a smaller colour spread).
  int jitter_rounds = 0;
  double jitter_cells = 0.25;
  // Seed of the candidates and the jitter.
  uint64_t seed = 1;
  // Side of the merge's voxel grid, finest cells; 0 = the dense cloud's median
  // point spacing (so the merge thins the dense cloud as little as it can),
  // half a cell when there is no dense cloud.
  double merge_voxel_cells = 0.0;
  Status Check() const;
};

struct PlausiblePointsStats {
  int64_t shell_cells = 0;     // occupied cells within shell_cells of the surface
  int64_t hole_cells = 0;      // shell cells near no dense point
  int64_t candidates = 0;      // drawn
  int64_t plausible = 0;       // kept
  int64_t jitter_moves = 0;    // moves the jitter kept
  int64_t dense_points = 0;    // the dense cloud's
  int64_t merged_points = 0;   // after the voxel grid
  int64_t views_with_depth = 0;
  double seconds = 0.0;
};

struct PlausiblePoints {
  std::shared_ptr<open3d::geometry::PointCloud> added;   // the kept points (colours, normals)
  std::shared_ptr<open3d::geometry::PointCloud> merged;  // dense + added on the voxel grid
  PlausiblePointsStats stats;
};

// How plausible a model point is to the views (for the tests and the jitter).
struct Plausibility {
  int visible = 0;
  int agreeing = 0;
  double plausibility = 0.0;          // agreeing / visible (0 when none visible)
  double spread = 0.0;                // largest per-channel std of the agreeing colours
  Eigen::Vector3d color_rgb = Eigen::Vector3d::Zero();  // mean of the agreeing colours, 0..1
  Eigen::Vector3d toward_views = Eigen::Vector3d::Zero();  // mean unit direction to the agreeing cameras
  std::vector<int> seen_by;           // the visible views' indices
};

class PlausibilityTest {
 public:
  // kInvalidArgument naming the view for an image or mask of the wrong kind
  // (ColorViewCameras), a depth map that is not CV_32FC1 of its camera's
  // size, or depth maps that are not one per view (or none).
  static StatusOr<PlausibilityTest> Make(const HullGrid& grid, const std::vector<HullView>& views,
                                         const std::vector<HullDepthMap>& depth_maps,
                                         const PlausiblePointsOptions& options);
  Plausibility Evaluate(const Eigen::Vector3d& x_model) const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

// kInvalidArgument as PlausibilityTest::Make or for bad options,
// kFailedPrecondition when the hull has no surface.
StatusOr<PlausiblePoints> FillPlausiblePoints(const HullGrid& grid, const std::vector<HullView>& views,
                                              const std::vector<HullDepthMap>& depth_maps,
                                              const open3d::geometry::PointCloud& dense,
                                              const PlausiblePointsOptions& options,
                                              const std::function<void(const std::string&)>& progress = {});

}  // namespace viewsphere
