// Automatic cleanup of a dense point cloud around the object: crop to the
// object volume, statistical outliers, the support plane (table) by RANSAC,
// and the connected component(s) at the object centre (DBSCAN). Open3D does
// the neighbour searches, outlier statistics, RANSAC and clustering.
//
// Lengths are in model units; the ones that depend on the cloud's density are
// given as multiples of the point spacing (median nearest-neighbour distance),
// so the same options work in any SfM gauge.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"
#include "recon/sfm/object_volume.h"

namespace open3d::geometry {
class PointCloud;
}  // namespace open3d::geometry

namespace viewsphere {

struct CleanupOptions {
  // Crop to the object box grown by this fraction of its size per side
  // (needs SESSION/model/object.json; skipped without a volume).
  bool crop_to_volume = true;
  double crop_margin = 0.15;
  // Statistical outliers: a point whose mean distance to its
  // `outlier_neighbors` nearest neighbours exceeds the cloud's mean by
  // `outlier_std_ratio` standard deviations is removed.
  bool remove_outliers = true;
  int outlier_neighbors = 20;
  double outlier_std_ratio = 2.5;
  // Support plane (table): RANSAC inlier distance in point spacings, iterations.
  bool remove_plane = true;
  double plane_distance_spacings = 2.0;
  int plane_iterations = 1000;
  // With a volume the plane must be within this angle of the object's z axis
  // and, when support_z is known, is searched among points within
  // `plane_band` (fraction of the box height) of it.
  double plane_max_angle_deg = 15.0;
  double plane_band = 0.2;
  // With a volume, the plane is fitted to the points (cropped or not) inside
  // the box grown by this fraction per side: the table around the object.
  double plane_search_margin = 1.0;
  // Without a volume the largest plane is removed only when it holds at
  // least this share of the points (otherwise there is no table in view).
  double plane_min_fraction = 0.1;
  // Points are removed up to this many robust standard deviations of the
  // plane residuals above the plane (at least the RANSAC distance), and
  // everything below it when the object side is known (a volume).
  double plane_thickness_sigmas = 3.0;
  // Connected components (DBSCAN): eps in point spacings, core-point size.
  // The median nearest-neighbour distance of a randomly sampled surface is
  // about half its mean spacing: a disc of 5 spacings holds ~17 points, so
  // 6 keeps sparser parts of the object connected.
  bool keep_central_components = true;
  double cluster_eps_spacings = 5.0;
  int cluster_min_points = 6;
  // Besides the main component (most points inside the volume box, else the
  // largest), keep components with at least this share of the main one's
  // points that lie mostly inside the box.
  double cluster_min_fraction = 0.05;
  // Clouds with fewer points are refused (nothing meaningful to clean).
  int min_points = 100;
  // Seed of RANSAC (Open3D's global generator is seeded with it).
  uint64_t seed = 1;
  Status Check() const;
};

// One stage of the automatic cleanup.
struct CleanupStage {
  std::string name;             // "crop", "outliers", "plane", "components"
  std::vector<size_t> removed;  // indices into the input cloud
  std::string detail;           // e.g. the plane found, the components kept
  double seconds = 0.0;
};

struct CleanupResult {
  double point_spacing = 0.0;  // median nearest-neighbour distance of the input
  std::optional<Eigen::Vector4d> plane;  // n.x + d = 0, n towards the object, when removed
  std::vector<CleanupStage> stages;
  std::vector<size_t> kept;  // indices into the input cloud, ascending
};

// Runs the stages in order (crop, outliers, plane, components). `volume` may
// be null. kFailedPrecondition when the cloud has fewer than min_points
// points; the stages report what they removed through `progress` too.
StatusOr<CleanupResult> AutomaticCleanup(const open3d::geometry::PointCloud& cloud, const ObjectVolume* volume,
                                         const CleanupOptions& options,
                                         const std::function<void(const std::string&)>& progress = {});

// Median nearest-neighbour distance (Open3D KD-tree), on at most `max_samples`
// points spread evenly over the cloud; 0 for fewer than 2 points.
// The plane of the surface at a seed plane (the GUI's three clicked points):
// RANSAC (Open3D's SegmentPlane, seeded) among the points within `band` of
// `seed_plane`, inliers within `inlier_distance`, then least squares on the
// inliers. With a volume, points over the object's footprint are left out
// (its lower walls, denser than the table, would outvote it). The normal
// keeps the seed's side. kFailedPrecondition when fewer than 10 points are in
// the band.
StatusOr<Eigen::Vector4d> SnapPlaneToCloud(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector4d& seed_plane,
                                           double band, double inlier_distance, const ObjectVolume* volume,
                                           int seed = 1);

double MedianPointSpacing(const open3d::geometry::PointCloud& cloud, size_t max_samples = 20000);

}  // namespace viewsphere
