// CPU PatchMatch multi-view stereo for one reference view (after Gipuma,
// Galliani et al. 2015, and ACMH, Xu & Tao 2019): a depth and a normal per
// pixel, scored by normalised cross-correlation (NCC) of a sparsely sampled
// window warped by the plane-induced homography into each source view; the
// cost of a hypothesis is the mean of the best `num_best_sources` source
// costs (robust to occlusion). Random initialisation inside the depth range,
// red-black checkerboard propagation (every pixel of one colour updates from
// the other colour's pixels at distance 1 and `far_neighbor_distance`, so a
// colour's pixels are independent), and random refinement with shrinking
// perturbations.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "capture/geometry.h"
#include "capture/status.h"
#include "recon/sfm/colmap_model.h"

namespace viewsphere {

struct PatchMatchOptions {
  // NCC window: offsets -radius..radius in steps of `window_step` on both axes
  // (radius 4, step 2: 5x5 = 25 samples covering 9x9 pixels).
  int window_radius = 4;
  int window_step = 2;
  // Propagation + refinement sweeps (each sweep updates both colours once).
  int num_iterations = 3;
  // Cost of a hypothesis: mean of this many best source costs (1 - NCC).
  int num_best_sources = 3;
  // Checkerboard propagation reads the other colour at distance 1 and at this
  // (odd) distance along both axes.
  int far_neighbor_distance = 5;
  // Hypotheses whose final cost (1 - NCC) is above this get no depth.
  double max_cost = 0.5;
  // Reference windows with a grey-level standard deviation below this (0-1
  // scale) carry no texture and get no depth.
  double min_texture_stddev = 0.004;
  // Refinement perturbation at the first sweep: depth by this fraction of the
  // depth range, normal by `normal_perturbation_rad`; halved each sweep.
  double depth_perturbation = 0.05;
  double normal_perturbation_rad = 0.4;
  // Seed of the random initialisation and refinement (per view: seed + image id).
  uint64_t seed = 1;
  Status Check() const;
};

// One view at the working resolution, undistorted (pinhole).
struct DenseView {
  image_id_t image_id = 0;
  std::string name;
  cv::Mat gray;   // CV_32F in [0, 1]
  cv::Mat color;  // CV_8UC3 BGR, same size
  cv::Mat roi;    // CV_8U, 255 where the reference view estimates depth (object box, mask)
  // Pinhole intrinsics in COLMAP's pixel convention (centre of the first pixel at 0.5).
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
  Rigid3d cam_from_world;
  // Depth (camera z) range of the object in this view.
  double min_depth = 0.0, max_depth = 0.0;

  int width() const { return gray.cols; }
  int height() const { return gray.rows; }
};

// Per-pixel result of one view. depth 0 = no estimate.
struct DepthNormalMap {
  cv::Mat depth;   // CV_32F, camera z
  cv::Mat normal;  // CV_32FC3, unit normal in the camera frame, facing the camera
  cv::Mat cost;    // CV_32F, 1 - NCC aggregated over the best sources (2 where none)
};

// Estimates the reference view's depth and normal maps from `sources` (at
// least one). Single-threaded and deterministic for a seed; callers run views
// in parallel.
DepthNormalMap RunPatchMatch(const DenseView& ref, const std::vector<const DenseView*>& sources,
                             const PatchMatchOptions& options);

}  // namespace viewsphere
