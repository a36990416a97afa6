// The automatic first guess of a shot's object mask: the object volume's box
// (object.json) and the sparse points, projected into the shot, seed OpenCV's
// GrabCut (outside the box: sure background; the points inside it above the
// support: sure object; the points the shot sees on the support or outside
// the box: sure background; the rest of the box: probable object, or
// probable background well outside the object points' convex hull); the
// largest component is kept and its small holes filled. AutoSegmentShots
// guesses every shot of a session twice: once in a widened box, then in the
// box that the first masks agree on in 3-D (the capture loop's box of a
// textureless object is only a guess from the table's points).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/object_volume.h"

namespace viewsphere {

// One registered shot as the segmentation sees it.
struct SegmentView {
  std::string name;              // model image name ("0003.jpg")
  cv::Mat image;                 // CV_8UC3 BGR, the camera's size
  CameraIntrinsics camera;       // a model recon/sfm/camera.h projects
  Rigid3d cam_from_model;        // the model's pose of the shot
  // Sparse points (model coordinates) this shot observes: seen from here, so
  // never hidden behind the object.
  std::vector<Eigen::Vector3d> points;
};

struct AutoSegmentOptions {
  // The object box grown by this fraction of its size per side: a box fitted
  // tightly to the object would cut its outline off.
  double box_margin = 0.05;
  // GrabCut runs inside the projected box's bounding rectangle grown by this
  // fraction of its size per side (the background it learns from; the rest
  // of the image is background anyway), which keeps it fast on large shots.
  double roi_margin = 0.3;
  // Radius in pixels of the sure-object disc around each projected point.
  int point_radius_px = 2;
  // Points nearer the support plane (object.json's support_z) than this
  // fraction of the box height are left out: they are the table under the object.
  double support_band = 0.04;
  // Points nearer the box's sides than this fraction of its size are left
  // out: the box may hold some background at its edges.
  double side_band = 0.02;
  // Inside the box, what lies farther than this fraction of the projected
  // box's diagonal outside the convex hull of the seeding points is probable
  // background (a loose box holds clutter at its corners); < 0 = off, and off
  // for a shot with fewer than `min_hull_points` seeding points.
  double point_hull_margin = 0.04;
  int min_hull_points = 12;
  // Radius in pixels of the sure-background disc around each projected point
  // the shot observes that is not the object's: on or under the support
  // plane (within `table_band`), or outside the box grown by `search_margin`.
  // The shot sees such a point, so no part of the object hides it. < 0 = off.
  int background_point_radius_px = 1;
  // Points within this fraction of the box height of the support plane, or
  // under it, are the table.
  double table_band = 0.015;
  // AutoSegmentShots' first round: the box grown by this fraction of its size
  // per side is probable background beyond the box (a loop's box may cut the
  // object off), sure background beyond that.
  double search_margin = 0.5;
  // AutoSegmentShots' carve: voxels along the widened box's longest side...
  int carve_resolution = 80;
  // ... kept when at least this fraction of the shots that see them have them
  // inside their first-round mask, and at least `carve_min_views` and this
  // fraction of all shots see them (voxels near a few cameras, seen by few
  // shots, are hardly constrained).
  double carve_agreement = 0.9;
  int carve_min_views = 3;
  double carve_min_seen = 0.5;
  // The kept voxels' bounds shrunk by this many voxels per side are the second
  // round's box: masks agreeing in 3-D hold more than the object (a visual
  // hull's excess, outline errors of a pixel or two, the voxels' size);
  // bench_segment's 12 synthetic shots: 0.882 grown by a voxel, 0.926 shrunk by 2.
  double carve_shrink_voxels = 2.0;
  // GrabCut iterations.
  int iterations = 4;
  // Holes of the kept component smaller than this fraction of its area are
  // filled (speckles); larger ones (a handle's opening) stay.
  double max_hole_fraction = 0.02;
  Status Check() const;
};

// What the guess of one shot was made from.
struct AutoSegmentStats {
  int seed_points = 0;   // projected points taken as sure object
  bool box_seen = false; // the box projects into the image, in front of the camera
  double seconds = 0.0;
};

// The support (table) height along the object frame's z, relative to the
// volume's centre, from sparse points when object.json does not know it: the
// densest 2 %-of-the-box-height layer of the points over the box's footprint
// in the box's lower half, when it holds at least a quarter of them (and 30
// points). A table seen around the object is such a sheet; an object's own
// points are not. nullopt when no layer qualifies.
std::optional<double> EstimateSupportHeight(const std::vector<Eigen::Vector3d>& points_model,
                                            const ObjectVolume& volume);

// The support plane (the table) from sparse points: n.x + d = 0 in model
// coordinates, unit n toward the object (the object frame's z side). The
// plane within 30° of level (the object frame's x-y plane) that most points
// of the box's lower half (box grown by `search_margin`) lie within 1 % of
// the box height of, seeded RANSAC then least squares on its inliers, when
// they are at least a quarter of those points and 30. A table seen around
// the object is such a sheet; nullopt when no plane qualifies.
std::optional<Eigen::Vector4d> FitSupportPlane(const std::vector<Eigen::Vector3d>& points_model,
                                               const ObjectVolume& volume, double search_margin);

// The guessed mask of `view` (CV_8UC1, 255 = object). An all-background mask
// when the box is behind the camera or outside the image (stats->box_seen false).
// `support_plane` (as FitSupportPlane's) tells table points; without it the
// volume's support_z does (the plane z = support_z of the object frame), and
// without that no point is the table. `search_margin` > 0: the box grown by
// that fraction per side is probable background (AutoSegmentShots' first round).
// kInvalidArgument naming the shot when its image is not the camera's size.
StatusOr<cv::Mat> AutoSegment(const SegmentView& view, const ObjectVolume& volume, const AutoSegmentOptions& options,
                              AutoSegmentStats* stats = nullptr,
                              const std::optional<Eigen::Vector4d>& support_plane = std::nullopt,
                              double search_margin = 0.0);

// Every shot's guess, in two rounds: AutoSegment in the box widened by
// `search_margin`; then the voxels of the widened box above the support that
// the masks agree on (`carve_agreement`), their largest 26-connected
// component's bounds as the box (the object frame's axes, shrunk by
// `carve_shrink_voxels`), and AutoSegment again in that box. When nothing is agreed on, the first
// round's masks.
struct AutoSegmentResult {
  std::vector<cv::Mat> masks;            // per view, in order
  std::vector<AutoSegmentStats> shots;   // of the round that made the mask
  ObjectVolume volume;                   // the box the masks come from
  bool box_from_masks = false;           // the second round ran
  int carved_voxels = 0;                 // in the kept component
};
StatusOr<AutoSegmentResult> AutoSegmentShots(const std::vector<SegmentView>& views, const ObjectVolume& volume,
                                             const std::optional<Eigen::Vector4d>& support_plane,
                                             const AutoSegmentOptions& options);

// The largest 8-connected component of `mask` (non-zero = object) as 0/255,
// its holes smaller than `max_hole_fraction` of its area filled.
cv::Mat KeepLargestComponent(const cv::Mat& mask, double max_hole_fraction);

}  // namespace viewsphere
