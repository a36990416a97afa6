// The automatic first guess of a shot's object mask: the object volume's box
// (object.json) and the sparse points inside it, projected into the shot,
// seed OpenCV's GrabCut (outside the box: sure background; the points,
// dilated: sure object; the rest of the box: probable object, or probable
// background well outside the points' convex hull); the largest
// component is kept and its small holes filled.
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

// The guessed mask of `view` (CV_8UC1, 255 = object). An all-background mask
// when the box is behind the camera or outside the image (stats->box_seen false).
// kInvalidArgument naming the shot when its image is not the camera's size.
StatusOr<cv::Mat> AutoSegment(const SegmentView& view, const ObjectVolume& volume, const AutoSegmentOptions& options,
                              AutoSegmentStats* stats = nullptr);

// The largest 8-connected component of `mask` (non-zero = object) as 0/255,
// its holes smaller than `max_hole_fraction` of its area filled.
cv::Mat KeepLargestComponent(const cv::Mat& mask, double max_hole_fraction);

}  // namespace viewsphere
