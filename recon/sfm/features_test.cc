// SIFT extraction and matching on a real image and a real pair
// (templeSparseRing): keypoints in COLMAP's pixel convention without OpenCV
// 4.6's quarter-pixel bias, and guided matching under known poses.
#include "recon/sfm/features.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "recon/sfm/eval.h"

namespace viewsphere {
namespace {

const std::string kTempleDir = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets/middlebury_templeSparseRing";

// Mean offset of keypoints from where the image turned by 180 degrees puts
// them: a keypoint at (x, y) must reappear at (W - x, H - y) in COLMAP's
// convention, so the mean of x + x' - W over pairs is twice a common bias.
Eigen::Vector2d CommonBias(const cv::Mat& image, int* num_pairs) {
  cv::Mat turned;
  cv::flip(image, turned, -1);
  SiftOptions options;
  const SiftFeatures a = ExtractSiftFeatures(image, options);
  const SiftFeatures b = ExtractSiftFeatures(turned, options);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  *num_pairs = 0;
  for (const SiftKeypoint& ka : a.keypoints) {
    const Eigen::Vector2d expected(image.cols - ka.x, image.rows - ka.y);
    const SiftKeypoint* best = nullptr;
    double best_distance = 0.75;
    for (const SiftKeypoint& kb : b.keypoints) {
      if (std::abs(kb.scale - ka.scale) > 0.1 * ka.scale) continue;
      const double distance = (Eigen::Vector2d(kb.x, kb.y) - expected).norm();
      if (distance < best_distance) {
        best_distance = distance;
        best = &kb;
      }
    }
    if (best == nullptr) continue;
    sum += Eigen::Vector2d(ka.x + best->x - image.cols, ka.y + best->y - image.rows);
    ++*num_pairs;
  }
  return *num_pairs > 0 ? Eigen::Vector2d(sum / (2.0 * *num_pairs)) : Eigen::Vector2d::Zero();
}

TEST(SiftFeaturesTest, KeypointsCarryNoCommonBias) {
  const cv::Mat image = cv::imread(kTempleDir + "/templeSR0001.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty()) << "dataset missing: " << kTempleDir;
  int num_pairs = 0;
  const Eigen::Vector2d bias = CommonBias(image, &num_pairs);
  ASSERT_GE(num_pairs, 300);
  std::printf("common keypoint bias (%.3f, %.3f) px over %d pairs\n", bias.x(), bias.y(), num_pairs);
  // Uncorrected, OpenCV 4.6 gives +0.25 px on both axes.
  EXPECT_LT(std::abs(bias.x()), 0.05) << "pairs " << num_pairs;
  EXPECT_LT(std::abs(bias.y()), 0.05) << "pairs " << num_pairs;
}

// Normalized coordinates of keypoints under a Middlebury K.
std::vector<Eigen::Vector2d> Normalized(const SiftFeatures& features, const Eigen::Matrix3d& K) {
  std::vector<Eigen::Vector2d> out;
  for (const SiftKeypoint& k : features.keypoints)
    out.push_back(Eigen::Vector2d((k.x - 0.5 - K(0, 2)) / K(0, 0), (k.y - 0.5 - K(1, 2)) / K(1, 1)));
  return out;
}

double EpipolarDistance(const Eigen::Matrix3d& E, const Eigen::Vector2d& x1, const Eigen::Vector2d& x2) {
  const Eigen::Vector3d line = E * Eigen::Vector3d(x1.x(), x1.y(), 1.0);
  return std::abs(line.dot(Eigen::Vector3d(x2.x(), x2.y(), 1.0))) / line.head<2>().norm();
}

TEST(SiftFeaturesTest, GuidedMatchingKeepsTheEpipolarMatchesOfTheFullComparison) {
  StatusOr<std::map<std::string, MiddleburyCamera>> truth = ReadMiddleburyCameras(kTempleDir + "/templeSR_par.txt");
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  const MiddleburyCamera& c1 = truth->at("templeSR0001.png");
  const MiddleburyCamera& c2 = truth->at("templeSR0002.png");
  const SiftOptions options;
  const SiftFeatures f1 = ExtractSiftFeatures(cv::imread(kTempleDir + "/templeSR0001.png"), options);
  const SiftFeatures f2 = ExtractSiftFeatures(cv::imread(kTempleDir + "/templeSR0002.png"), options);
  const std::vector<Eigen::Vector2d> n1 = Normalized(f1, c1.K);
  const std::vector<Eigen::Vector2d> n2 = Normalized(f2, c2.K);
  const Rigid3d second_from_first = c2.cam_from_world * c1.cam_from_world.Inverse();
  const Eigen::Vector3d t = second_from_first.translation;
  Eigen::Matrix3d skew;
  skew << 0.0, -t.z(), t.y(), t.z(), 0.0, -t.x(), -t.y(), t.x(), 0.0;
  const Eigen::Matrix3d E = skew * second_from_first.rotation.toRotationMatrix();
  const double threshold = 4.0 / c1.K(0, 0);

  const SiftMatchOptions match_options;
  std::set<std::pair<uint32_t, uint32_t>> full_on_lines;
  for (const FeatureMatch& m : MatchSiftFeatures(f1.descriptors, f2.descriptors, match_options))
    if (EpipolarDistance(E, n1[m.idx1], n2[m.idx2]) <= threshold) full_on_lines.insert({m.idx1, m.idx2});
  ASSERT_GE(full_on_lines.size(), 200u);

  const std::vector<FeatureMatch> guided =
      MatchSiftFeaturesGuided(f1.descriptors, f2.descriptors, n1, n2, E, threshold, match_options);
  int kept = 0;
  for (const FeatureMatch& m : guided) {
    EXPECT_LE(EpipolarDistance(E, n1[m.idx1], n2[m.idx2]), threshold * (1.0 + 1e-4));
    kept += full_on_lines.count({m.idx1, m.idx2});
  }
  // Among candidates on the line the ratio test has fewer rivals: at least
  // the full comparison's epipolar matches, nearly all of them the same.
  EXPECT_GE(guided.size(), full_on_lines.size());
  EXPECT_GE(kept, static_cast<int>(0.9 * full_on_lines.size()));
}

}  // namespace
}  // namespace viewsphere
