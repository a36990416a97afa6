// Source views for each reference view of the multi-view stereo.
//
// With sparse points (the usual case) a pair (i, j) scores the points both
// images observe, each weighted by its triangulation angle theta as in
// MVSNet's view selection (Yao et al. 2018): G(theta) = exp(-(theta -
// theta0)^2 / (2 sigma^2)) with sigma = sigma_below for theta < theta0 and
// sigma_above otherwise. Small angles give poor depth, large ones poor
// photo-consistency; shared points say that the views overlap at all (COLMAP's
// patch_match_stereo also ranks sources by shared points and triangulation angle).
// Pairs with fewer than min_shared_points points are never chosen.
//
// Without sparse points (a model written from known cameras), the angle is
// the one between the two camera centres seen from `fallback_center` (the
// object centre), and views that do not both look towards it are skipped.
#pragma once

#include <map>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"
#include "recon/sfm/colmap_model.h"

namespace viewsphere {

struct ViewSelectionOptions {
  // Source views kept per reference view (best scores first).
  int num_neighbors = 4;
  // Preferred triangulation angle and the widths of the weight below / above it, degrees.
  double theta0_deg = 10.0;
  double sigma_below_deg = 4.0;
  double sigma_above_deg = 15.0;
  // Pairs sharing fewer sparse points are not neighbours (when the model has points).
  int min_shared_points = 8;
  // Pairs with a triangulation angle below this are never neighbours (no depth
  // resolution), degrees.
  double min_angle_deg = 2.0;
  Status Check() const;
};

// Neighbours of every image of `model`, best first (possibly fewer than
// num_neighbors, possibly none). `fallback_center` is used when the model has
// no sparse points; without it every other image counts with a score from the
// angle between the optical axes.
std::map<image_id_t, std::vector<image_id_t>> SelectSourceViews(
    const SparseModel& model, const ViewSelectionOptions& options,
    const std::optional<Eigen::Vector3d>& fallback_center = std::nullopt);

}  // namespace viewsphere
