// From per-view depth/normal maps to one coloured point cloud: a geometric
// consistency check against the neighbours' depth maps, fusion of the
// consistent pixels into points, and the accuracy/completeness figures used by
// tests and benchmarks. PLY files go through recon/cloud/ply.h.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"
#include "recon/dense/patch_match.h"

namespace viewsphere {

struct FusionOptions {
  // A pixel is kept (check) or fused (fusion) when at least this many neighbour
  // views agree with it.
  int min_consistent_views = 2;
  // Agreement: the neighbour's depth at the projected pixel, projected back,
  // lands within this many pixels of the pixel ...
  double max_reprojection_px = 1.0;
  // ... the projected depth differs from the neighbour's by at most this fraction ...
  double max_relative_depth_error = 0.005;
  // ... and (fusion only) the normals differ by at most this angle, degrees.
  double max_normal_error_deg = 30.0;
  Status Check() const;
};

// The reference view's maps with every pixel zeroed that fewer than
// min_consistent_views of `neighbors` confirm (depth and normal both zero).
// `maps[k]` belongs to `views[k]`; `neighbors` index into `views`.
DepthNormalMap FilterGeometricConsistency(size_t ref, const std::vector<DenseView>& views,
                                          const std::vector<DepthNormalMap>& maps, const std::vector<size_t>& neighbors,
                                          const FusionOptions& options);

// The fused cloud (converted to Open3D's for recon/cloud/ply.h by the caller).
struct PointCloudData {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;               // unit, outward (towards the cameras); empty when unknown
  std::vector<std::array<uint8_t, 3>> colors;         // RGB
  size_t size() const { return points.size(); }
};

// Fuses the (filtered) maps: every unused pixel with depth gathers the
// agreeing pixels of its neighbour views (marked used, so no pixel yields two
// points); groups of >= 1 + min_consistent_views pixels become one point with
// the mean position, normal and colour. `neighbors[k]` index into `views`.
PointCloudData FuseDepthMaps(const std::vector<DenseView>& views, const std::vector<DepthNormalMap>& maps,
                             const std::vector<std::vector<size_t>>& neighbors, const FusionOptions& options);

struct CloudAccuracy {
  double tau = 0.0;           // distance threshold, same units as the clouds
  double accuracy = 0.0;      // fraction of cloud points within tau of the reference
  double completeness = 0.0;  // fraction of reference points within tau of the cloud
  double fscore = 0.0;        // harmonic mean of the two
  double median_error = 0.0;  // median cloud-to-reference distance
};
// Accuracy and completeness of `cloud` against reference samples of the true surface.
CloudAccuracy EvaluatePointCloud(const std::vector<Eigen::Vector3d>& cloud,
                                 const std::vector<Eigen::Vector3d>& reference, double tau);

}  // namespace viewsphere
