// SIFT features in process (OpenCV's cv::SIFT) in COLMAP's format, and
// descriptor matching the way COLMAP's CPU matcher does it (dot products of
// L1-root descriptors, ratio test, distance limit, cross check), computed
// as one matrix product per image pair.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "capture/status.h"

namespace viewsphere {

struct SiftOptions {
  // Images larger than this (either side, pixels) are downscaled for
  // extraction; keypoints are scaled back to the full image. 0 = never.
  int max_image_size = 1600;
  // Keep at most this many keypoints (the strongest responses); bounds the
  // matching cost, which grows with the square of it.
  int max_num_features = 4000;
  // OpenCV's contrast threshold (it divides it by the 3 layers per octave):
  // 0.02 is COLMAP's peak threshold 0.02/3.
  double contrast_threshold = 0.02;
  // Edge response threshold (COLMAP's and Lowe's 10).
  double edge_threshold = 10.0;

  Status Check() const;
};

// One keypoint in COLMAP's conventions: pixel coordinates with the centre of
// the top-left pixel at (0.5, 0.5), scale in pixels, orientation in radians.
struct SiftKeypoint {
  float x = 0.0f;
  float y = 0.0f;
  float scale = 1.0f;
  float orientation = 0.0f;
};

// 128-D SIFT descriptors, one row per keypoint, normalized like COLMAP's:
// L1 normalization, element-wise square root (L1-root), times 512, clamped to 255.
using SiftDescriptors = Eigen::Matrix<uint8_t, Eigen::Dynamic, 128, Eigen::RowMajor>;

struct SiftFeatures {
  int image_width = 0;  // of the full image the keypoints refer to
  int image_height = 0;
  std::vector<SiftKeypoint> keypoints;
  SiftDescriptors descriptors;
  std::vector<std::array<uint8_t, 3>> colors;  // RGB of the image at each keypoint
};

// Features of an 8-bit gray or BGR image.
SiftFeatures ExtractSiftFeatures(const cv::Mat& image, const SiftOptions& options);

struct SiftMatchOptions {
  // Lowe's ratio test on descriptor angles: best < max_ratio * second best.
  double max_ratio = 0.8;
  // Largest descriptor angle (radians) of a match (COLMAP's max_distance).
  double max_distance = 0.7;
  // Keep only mutual best matches.
  bool cross_check = true;

  Status Check() const;
};

struct FeatureMatch {
  uint32_t idx1 = 0;  // keypoint index in the first image
  uint32_t idx2 = 0;  // keypoint index in the second image
};

// Matches between two descriptor sets (in index order of the first).
std::vector<FeatureMatch> MatchSiftFeatures(const SiftDescriptors& descriptors1, const SiftDescriptors& descriptors2,
                                            const SiftMatchOptions& options);

// Guided matching (COLMAP's guided_matching) for two shots whose poses are
// known: only keypoint pairs within `max_epipolar_error` (normalized image
// units) of each other's epipolar line under `E` (x2^T E x1 = 0 for the
// normalized, undistorted coordinates) are compared, and the ratio test and
// cross check run among those. Compares ~1-2 % of the pairs the full product
// does; used for the second round of matches of a registered shot.
std::vector<FeatureMatch> MatchSiftFeaturesGuided(const SiftDescriptors& descriptors1,
                                                  const SiftDescriptors& descriptors2,
                                                  const std::vector<Eigen::Vector2d>& normalized1,
                                                  const std::vector<Eigen::Vector2d>& normalized2,
                                                  const Eigen::Matrix3d& E, double max_epipolar_error,
                                                  const SiftMatchOptions& options);

}  // namespace viewsphere
