#include "recon/sfm/features.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <tuple>

namespace viewsphere {

namespace {

// Descriptor rows per block of the distance matrix: bounds its memory to
// kBlockRows x (features of the second image) floats.
constexpr int kBlockRows = 1024;

Eigen::Matrix<float, Eigen::Dynamic, 128, Eigen::RowMajor> ToFloat(const SiftDescriptors& descriptors) {
  return descriptors.cast<float>();
}

// Best and second-best dot product (larger = closer) seen for one descriptor.
struct BestTwo {
  float best = -1.0f;
  float second = -1.0f;
  int best_index = -1;
  void Offer(float value, int index) {
    if (value > best) {
      second = best;
      best = value;
      best_index = index;
    } else if (value > second) {
      second = value;
    }
  }
};

// The index of the best match when it passes the distance and ratio tests, else -1.
int Accept(const BestTwo& candidates, const SiftMatchOptions& options) {
  if (candidates.best_index < 0) return -1;
  // Descriptors are scaled by 512, so dot products by 512^2.
  constexpr float kDotScale = 1.0f / (512.0f * 512.0f);
  const double best_angle = std::acos(std::min(1.0f, candidates.best * kDotScale));
  const double second_angle = std::acos(std::min(1.0f, std::max(0.0f, candidates.second * kDotScale)));
  if (best_angle > options.max_distance) return -1;
  if (best_angle >= options.max_ratio * second_angle) return -1;
  return candidates.best_index;
}

// The matches whose best candidates pass the tests (and, with cross check,
// are each other's best).
std::vector<FeatureMatch> AcceptedMatches(const std::vector<BestTwo>& best12, const std::vector<BestTwo>& best21,
                                          const SiftMatchOptions& options) {
  std::vector<FeatureMatch> matches;
  for (size_t i = 0; i < best12.size(); ++i) {
    const int j = Accept(best12[i], options);
    if (j < 0) continue;
    if (options.cross_check && Accept(best21[j], options) != static_cast<int>(i)) continue;
    matches.push_back({static_cast<uint32_t>(i), static_cast<uint32_t>(j)});
  }
  return matches;
}

}  // namespace

Status SiftOptions::Check() const {
  if (max_image_size < 0) return Status(StatusCode::kInvalidArgument, "SIFT max_image_size must be >= 0");
  if (max_num_features < 1) return Status(StatusCode::kInvalidArgument, "SIFT max_num_features must be >= 1");
  if (contrast_threshold <= 0.0) return Status(StatusCode::kInvalidArgument, "SIFT contrast_threshold must be > 0");
  if (edge_threshold <= 0.0) return Status(StatusCode::kInvalidArgument, "SIFT edge_threshold must be > 0");
  return Status::Ok();
}

Status SiftMatchOptions::Check() const {
  if (max_ratio <= 0.0 || max_ratio > 1.0)
    return Status(StatusCode::kInvalidArgument, "SIFT matching max_ratio must be in (0, 1]");
  if (max_distance <= 0.0) return Status(StatusCode::kInvalidArgument, "SIFT matching max_distance must be > 0");
  return Status::Ok();
}

SiftFeatures ExtractSiftFeatures(const cv::Mat& image, const SiftOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  VS_CHECK(!image.empty() && image.depth() == CV_8U && (image.channels() == 1 || image.channels() == 3));
  SiftFeatures features;
  features.image_width = image.cols;
  features.image_height = image.rows;

  cv::Mat gray;
  if (image.channels() == 3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else {
    gray = image;
  }
  double scale_x = 1.0;
  double scale_y = 1.0;
  const int longest = std::max(image.cols, image.rows);
  if (options.max_image_size > 0 && longest > options.max_image_size) {
    const double scale = static_cast<double>(options.max_image_size) / longest;
    const int width = std::max(1, static_cast<int>(image.cols * scale));
    const int height = std::max(1, static_cast<int>(image.rows * scale));
    cv::Mat resized;
    cv::resize(gray, resized, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    gray = resized;
    // Per axis, since rounding makes them differ slightly from `scale`.
    scale_x = static_cast<double>(image.cols) / width;
    scale_y = static_cast<double>(image.rows) / height;
  }

  cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(options.max_num_features, 3, options.contrast_threshold, options.edge_threshold, 1.6);
  std::vector<cv::KeyPoint> cv_keypoints;
  cv::Mat cv_descriptors;
  sift->detectAndCompute(gray, cv::noArray(), cv_keypoints, cv_descriptors);
  if (cv_keypoints.empty()) return features;
  VS_CHECK(cv_descriptors.type() == CV_32F && cv_descriptors.cols == 128 &&
           cv_descriptors.rows == static_cast<int>(cv_keypoints.size()));

  const int n = static_cast<int>(cv_keypoints.size());
  // OpenCV's threads emit keypoints in a scheduling-dependent order; a fixed
  // order makes RANSAC, and so the whole reconstruction, repeatable.
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const cv::KeyPoint& ka = cv_keypoints[a];
    const cv::KeyPoint& kb = cv_keypoints[b];
    return std::tie(ka.pt.y, ka.pt.x, ka.size, ka.angle, ka.response) <
           std::tie(kb.pt.y, kb.pt.x, kb.size, kb.angle, kb.response);
  });
  features.keypoints.resize(n);
  features.descriptors.resize(n, 128);
  features.colors.resize(n);
  for (int i = 0; i < n; ++i) {
    const cv::KeyPoint& kp = cv_keypoints[order[i]];
    SiftKeypoint& keypoint = features.keypoints[i];
    // OpenCV puts the centre of the top-left pixel at 0, COLMAP at 0.5. And
    // OpenCV 4.6's SIFT reports every keypoint 0.25 px right of and below
    // where it is: its doubled first octave is resampled pixel-centre aligned
    // but read back as x' = 2x (opencv/opencv#23123, fixed only by 4.8's
    // enable_precise_upscale). A bias common to all keypoints acts like a
    // shifted principal point: a rotation error of ~0.02 degrees per camera.
    constexpr double kOpenCvUpscaleBias = 0.25;
    keypoint.x = static_cast<float>((kp.pt.x + 0.5 - kOpenCvUpscaleBias) * scale_x);
    keypoint.y = static_cast<float>((kp.pt.y + 0.5 - kOpenCvUpscaleBias) * scale_y);
    keypoint.scale = static_cast<float>(0.5 * kp.size * 0.5 * (scale_x + scale_y));
    keypoint.orientation = static_cast<float>(kp.angle * M_PI / 180.0);

    const int px = std::clamp(static_cast<int>(keypoint.x), 0, image.cols - 1);
    const int py = std::clamp(static_cast<int>(keypoint.y), 0, image.rows - 1);
    if (image.channels() == 3) {
      const cv::Vec3b bgr = image.at<cv::Vec3b>(py, px);
      features.colors[i] = {bgr[2], bgr[1], bgr[0]};
    } else {
      const uint8_t v = image.at<uint8_t>(py, px);
      features.colors[i] = {v, v, v};
    }

    const float* row = cv_descriptors.ptr<float>(order[i]);
    double l1 = 0.0;
    for (int c = 0; c < 128; ++c) l1 += std::abs(row[c]);
    for (int c = 0; c < 128; ++c) {
      const double root = l1 > 0.0 ? std::sqrt(std::abs(row[c]) / l1) : 0.0;
      features.descriptors(i, c) = static_cast<uint8_t>(std::min(255.0, std::round(512.0 * root)));
    }
  }
  return features;
}

std::vector<FeatureMatch> MatchSiftFeatures(const SiftDescriptors& descriptors1, const SiftDescriptors& descriptors2,
                                            const SiftMatchOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  const int n1 = static_cast<int>(descriptors1.rows());
  const int n2 = static_cast<int>(descriptors2.rows());
  if (n1 < 2 || n2 < 2) return {};

  // Products of 8-bit values summed over 128 entries stay below 2^24, so
  // float dot products are exact.
  const Eigen::Matrix<float, Eigen::Dynamic, 128, Eigen::RowMajor> f1 = ToFloat(descriptors1);
  const Eigen::Matrix<float, Eigen::Dynamic, 128, Eigen::RowMajor> f2 = ToFloat(descriptors2);
  std::vector<BestTwo> best12(n1);
  std::vector<BestTwo> best21(n2);
  Eigen::MatrixXf dots;
  for (int start = 0; start < n1; start += kBlockRows) {
    const int rows = std::min(kBlockRows, n1 - start);
    dots.noalias() = f1.middleRows(start, rows) * f2.transpose();
    for (int j = 0; j < n2; ++j) {
      const float* column = dots.col(j).data();
      BestTwo& best_for_j = best21[j];
      for (int r = 0; r < rows; ++r) {
        const float value = column[r];
        best12[start + r].Offer(value, j);
        best_for_j.Offer(value, start + r);
      }
    }
  }
  return AcceptedMatches(best12, best21, options);
}

std::vector<FeatureMatch> MatchSiftFeaturesGuided(const SiftDescriptors& descriptors1,
                                                  const SiftDescriptors& descriptors2,
                                                  const std::vector<Eigen::Vector2d>& normalized1,
                                                  const std::vector<Eigen::Vector2d>& normalized2,
                                                  const Eigen::Matrix3d& E, double max_epipolar_error,
                                                  const SiftMatchOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  const int n1 = static_cast<int>(descriptors1.rows());
  const int n2 = static_cast<int>(descriptors2.rows());
  VS_CHECK(static_cast<int>(normalized1.size()) == n1 && static_cast<int>(normalized2.size()) == n2);
  if (n1 < 1 || n2 < 1) return {};
  // Epipolar lines in the second image, scaled so that l . (x2, 1) is the
  // distance of x2 to the line.
  std::vector<Eigen::Vector3f> lines(n1);
  for (int i = 0; i < n1; ++i) {
    const Eigen::Vector3d l = E * Eigen::Vector3d(normalized1[i].x(), normalized1[i].y(), 1.0);
    const double norm = l.head<2>().norm();
    lines[i] = norm > 0.0 ? Eigen::Vector3f((l / norm).cast<float>()) : Eigen::Vector3f(0.0f, 0.0f, 1e30f);
  }
  std::vector<float> x2(n2), y2(n2);
  for (int j = 0; j < n2; ++j) {
    x2[j] = static_cast<float>(normalized2[j].x());
    y2[j] = static_cast<float>(normalized2[j].y());
  }
  const Eigen::Matrix<float, Eigen::Dynamic, 128, Eigen::RowMajor> f1 = ToFloat(descriptors1);
  const Eigen::Matrix<float, Eigen::Dynamic, 128, Eigen::RowMajor> f2 = ToFloat(descriptors2);
  const float threshold = static_cast<float>(max_epipolar_error);
  std::vector<BestTwo> best12(n1);
  std::vector<BestTwo> best21(n2);
  for (int i = 0; i < n1; ++i) {
    const Eigen::Vector3f& l = lines[i];
    for (int j = 0; j < n2; ++j) {
      if (std::abs(l.x() * x2[j] + l.y() * y2[j] + l.z()) > threshold) continue;
      const float value = f1.row(i).dot(f2.row(j));
      best12[i].Offer(value, j);
      best21[j].Offer(value, i);
    }
  }
  return AcceptedMatches(best12, best21, options);
}

}  // namespace viewsphere
