// Image retrieval on real shots: the 16 templeSparseRing views with the
// Middlebury ground truth, plus 4 dinoSparseRing views of another object.
// A view's true neighbours (the views whose cameras are turned least from it)
// must rank high, and no view of the other object may rank above the temple's.
#include "recon/sfm/retrieval.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "recon/sfm/eval.h"

namespace viewsphere {
namespace {

const std::string kDatasets = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";

std::string Name(const char* prefix, int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%s%04d.png", prefix, index);
  return name;
}

TEST(ImageRetrievalTest, TrueNeighboursRankHighOnTheTempleRing) {
  StatusOr<std::map<std::string, MiddleburyCamera>> truth =
      ReadMiddleburyCameras(kDatasets + "/middlebury_templeSparseRing/templeSR_par.txt");
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  ASSERT_EQ(truth->size(), 16u);

  std::vector<SiftFeatures> features;
  std::vector<std::string> names;
  for (int i = 1; i <= 16; ++i) names.push_back(Name("templeSR", i));
  for (int i = 1; i <= 4; ++i) names.push_back(Name("dinoSR", 4 * i));
  for (const std::string& name : names) {
    const std::string dir = kDatasets + (name.rfind("temple", 0) == 0 ? "/middlebury_templeSparseRing/"
                                                                        : "/middlebury_dinoSparseRing/");
    const cv::Mat image = cv::imread(dir + name, cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty()) << dir + name;
    features.push_back(ExtractSiftFeatures(image, SiftOptions{}));
    ASSERT_GT(features.back().keypoints.size(), 100u) << name;
  }
  ImageRetrieval retrieval{RetrievalOptions{}};
  for (size_t i = 0; i < features.size(); ++i) retrieval.Add(static_cast<image_id_t>(i + 1), &features[i].descriptors);

  int hits_top3 = 0;
  int other_object_above = 0;
  for (int i = 0; i < 16; ++i) {
    // The two views turned least from view i.
    std::vector<std::pair<double, int>> by_angle;
    const Eigen::Quaterniond& qi = truth->at(names[i]).cam_from_world.rotation;
    for (int j = 0; j < 16; ++j)
      if (j != i) by_angle.push_back({qi.angularDistance(truth->at(names[j]).cam_from_world.rotation), j});
    std::sort(by_angle.begin(), by_angle.end());
    const std::vector<std::pair<image_id_t, double>> ranked = retrieval.Query(static_cast<image_id_t>(i + 1), -1);
    ASSERT_EQ(ranked.size(), names.size() - 1);
    bool hit = false;
    for (int r = 0; r < 3; ++r) {
      const int j = static_cast<int>(ranked[r].first) - 1;
      hit = hit || j == by_angle[0].second || j == by_angle[1].second;
    }
    hits_top3 += hit ? 1 : 0;
    // Every temple view must score above every dino view.
    double worst_temple = 1.0, best_dino = 0.0;
    for (const auto& [id, score] : ranked) {
      if (id <= 16) worst_temple = std::min(worst_temple, score);
      else best_dino = std::max(best_dino, score);
    }
    other_object_above += best_dino > worst_temple ? 1 : 0;
    std::printf("%s: retrieved %s %s %s (true nearest %s %s)\n", names[i].c_str(), names[ranked[0].first - 1].c_str(),
                names[ranked[1].first - 1].c_str(), names[ranked[2].first - 1].c_str(),
                names[by_angle[0].second].c_str(), names[by_angle[1].second].c_str());
  }
  std::printf("a true neighbour in the top 3: %d/16; queries with a dino view above a temple view: %d\n", hits_top3,
              other_object_above);
  // Random ranking puts one of 2 neighbours among 3 of 19 in ~30 % of queries.
  EXPECT_GE(hits_top3, 13);
  EXPECT_EQ(other_object_above, 0);
  EXPECT_GE(retrieval.NumTrainings(), 1);
  EXPECT_GT(retrieval.NumWords(), 100);

  // Repeatable: the same pool gives the same ranking.
  ImageRetrieval again{RetrievalOptions{}};
  for (size_t i = 0; i < features.size(); ++i) again.Add(static_cast<image_id_t>(i + 1), &features[i].descriptors);
  EXPECT_EQ(again.Query(5, 6), retrieval.Query(5, 6));
}

TEST(ImageRetrievalTest, SmallPoolsUnknownIdsAndRemoval) {
  const cv::Mat image = cv::imread(kDatasets + "/middlebury_templeSparseRing/templeSR0001.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  const SiftFeatures a = ExtractSiftFeatures(image, SiftOptions{});
  ImageRetrieval retrieval{RetrievalOptions{}};
  retrieval.Add(1, &a.descriptors);
  EXPECT_TRUE(retrieval.Query(1, 5).empty());  // nothing to rank against
  retrieval.Add(2, &a.descriptors);
  EXPECT_TRUE(retrieval.Query(3, 5).empty());  // unknown id
  const auto ranked = retrieval.Query(1, 5);
  ASSERT_EQ(ranked.size(), 1u);
  EXPECT_EQ(ranked[0].first, 2u);
  retrieval.Remove(2);
  EXPECT_TRUE(retrieval.Query(1, 5).empty());
}

TEST(ImageRetrievalTest, OptionsCheck) {
  EXPECT_TRUE(RetrievalOptions{}.Check().ok());
  RetrievalOptions bad;
  bad.num_words = 1;
  EXPECT_FALSE(bad.Check().ok());
  bad = RetrievalOptions{};
  bad.retrain_growth = 1.0;
  EXPECT_FALSE(bad.Check().ok());
  bad = RetrievalOptions{};
  bad.max_training_descriptors = 10;
  EXPECT_FALSE(bad.Check().ok());
}

}  // namespace
}  // namespace viewsphere
