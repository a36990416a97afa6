// Automatic cleanup on a labelled cloud of the synthetic world, in the model
// gauge of a synthetic session (its object.json drives crop and plane).
#include "recon/cloud/cleanup.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <open3d/geometry/PointCloud.h>

#include "recon/cloud/test_util.h"
#include "recon/sfm/object_volume.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using testing_util::PointLabel;

class AutomaticCleanupTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string((fs::temp_directory_path() / ("vs_cleanup_" + std::to_string(::getpid()))).string());
    fs::remove_all(*dir_);
    SyntheticSessionOptions options = SmallSessionOptions(160, 120, 150.0, 4, 2, 200);
    auto session = MakeDefaultSyntheticSession(*dir_, options);
    ASSERT_TRUE(session.ok()) << session.status().ToString();
    world_ = session->world.release();
    truth_ = new SyntheticSessionTruth(session->truth);
    auto volume = ReadObjectVolume(*dir_ + "/model/object.json");
    ASSERT_TRUE(volume.ok()) << volume.status().ToString();
    volume_ = new ObjectVolume(*volume);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete volume_;
    delete truth_;
    delete world_;
    delete dir_;
  }
  static std::string* dir_;
  static SyntheticWorld* world_;
  static SyntheticSessionTruth* truth_;
  static ObjectVolume* volume_;
};
std::string* AutomaticCleanupTest::dir_ = nullptr;
SyntheticWorld* AutomaticCleanupTest::world_ = nullptr;
SyntheticSessionTruth* AutomaticCleanupTest::truth_ = nullptr;
ObjectVolume* AutomaticCleanupTest::volume_ = nullptr;

TEST_F(AutomaticCleanupTest, RemovesTableBackgroundAndOutliersKeepsObject) {
  testing_util::LabelledCloudOptions cloud_options;
  const testing_util::LabelledCloud input = MakeLabelledCloud(*world_, truth_->model_from_world, cloud_options);
  CleanupOptions options;
  std::vector<std::string> lines;
  auto result = AutomaticCleanup(input.cloud, volume_, options, [&](const std::string& line) {
    std::fprintf(stderr, "%s\n", line.c_str());
    lines.push_back(line);
  });
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  const std::vector<double> kept = testing_util::KeptShareByLabel(input.labels, result->kept);
  for (const CleanupStage& stage : result->stages) {
    size_t object = 0;
    for (size_t i : stage.removed) object += input.labels[i] == PointLabel::kObject;
    std::fprintf(stderr, "stage %s removed %zu object points\n", stage.name.c_str(), object);
  }
  std::fprintf(stderr, "kept: object %.4f table %.4f background %.4f outliers %.4f\n", kept[0], kept[1], kept[2], kept[3]);
  EXPECT_GE(kept[static_cast<int>(PointLabel::kObject)], 0.98);
  EXPECT_LE(kept[static_cast<int>(PointLabel::kTable)], 0.02);
  EXPECT_LE(kept[static_cast<int>(PointLabel::kBackground)], 0.005);
  EXPECT_LE(kept[static_cast<int>(PointLabel::kOutlier)], 0.02);
  // Every stage reports, and the counts add up.
  ASSERT_EQ(result->stages.size(), 4u);
  EXPECT_EQ(lines.size(), 4u);
  size_t removed = 0;
  for (const CleanupStage& stage : result->stages) removed += stage.removed.size();
  EXPECT_EQ(removed + result->kept.size(), input.cloud.points_.size());
  // The plane found is the table: normal along the object's z, at support_z.
  ASSERT_TRUE(result->plane.has_value());
  const Eigen::Vector3d up = volume_->model_from_object.col(2);
  EXPECT_GT(result->plane->head<3>().dot(up), std::cos(1.0 * M_PI / 180.0));
  const double height_error = result->plane->head<3>().dot(volume_->center) + (*result->plane)[3] + volume_->support_z;
  EXPECT_LT(std::abs(height_error), 0.002 * truth_->model_from_world.scale);
}

TEST_F(AutomaticCleanupTest, WithoutVolumeKeepsLargestComponentAndDropsTable) {
  testing_util::LabelledCloudOptions cloud_options;
  cloud_options.scene_samples = 30000;
  const testing_util::LabelledCloud input = MakeLabelledCloud(*world_, truth_->model_from_world, cloud_options);
  // Without the volume nothing is cropped: keep it to the table's neighbourhood
  // the way a dense step restricted to the object would.
  std::vector<size_t> near;
  for (size_t i = 0; i < input.cloud.points_.size(); ++i) {
    if (volume_->Contains(input.cloud.points_[i], 0.5)) near.push_back(i);
  }
  const auto subset = input.cloud.SelectByIndex(near);
  std::vector<PointLabel> labels;
  for (size_t i : near) labels.push_back(input.labels[i]);
  auto result = AutomaticCleanup(*subset, nullptr, CleanupOptions());
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  const std::vector<double> kept = testing_util::KeptShareByLabel(labels, result->kept);
  std::fprintf(stderr, "no volume, kept: object %.4f table %.4f background %.4f outliers %.4f\n", kept[0], kept[1],
               kept[2], kept[3]);
  EXPECT_GE(kept[0], 0.95);
  EXPECT_LE(kept[1], 0.05);
}

TEST(AutomaticCleanup, RefusesTinyClouds) {
  open3d::geometry::PointCloud cloud;
  for (int i = 0; i < 20; ++i) cloud.points_.emplace_back(i, 0.0, 0.0);
  auto result = AutomaticCleanup(cloud, nullptr, CleanupOptions());
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(result.status().message().find("20 points"), std::string::npos) << result.status().message();
  EXPECT_FALSE(AutomaticCleanup(open3d::geometry::PointCloud(), nullptr, CleanupOptions()).ok());
}

TEST(AutomaticCleanup, BadOptionsAreRejected) {
  CleanupOptions options;
  options.cluster_eps_spacings = 0.0;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
  options = CleanupOptions();
  options.plane_max_angle_deg = 120.0;
  EXPECT_FALSE(options.Check().ok());
}

TEST(MedianPointSpacing, GridSpacing) {
  open3d::geometry::PointCloud cloud;
  for (int i = 0; i < 50; ++i) {
    for (int j = 0; j < 50; ++j) cloud.points_.emplace_back(0.01 * i, 0.01 * j, 0.0);
  }
  EXPECT_NEAR(MedianPointSpacing(cloud), 0.01, 1e-9);
  EXPECT_EQ(MedianPointSpacing(open3d::geometry::PointCloud()), 0.0);
}

}  // namespace
}  // namespace viewsphere
