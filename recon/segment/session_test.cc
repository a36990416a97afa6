// `viewsphere segment` end to end on a rendered session of the plain object:
// masks for every shot from strokes on one, that `hull` then carves; a bad
// strokes file is refused naming it, with the exit code of its kind.
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/durable_file.h"
#include "recon/segment/mask_iou.h"
#include "recon/segment/test_util.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

using viewsphere_test::Describe;
using viewsphere_test::RunResult;
using viewsphere_test::WithTimeout;

TEST(SegmentCliTest, MasksFromStrokesOnOneShotFeedTheHull) {
  viewsphere_test::TempDir temp;
  const std::string dir = temp.Sub("session");
  StatusOr<segment_test::TruthMasks> truth =
      segment_test::MakePlainSession(dir, SmallSessionOptions(320, 240, 300.0, 12, 6, 1500));
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  const std::string strokes_path = temp.Sub("strokes.json");
  ASSERT_TRUE(WriteFileDurably(strokes_path, StrokesToJson(segment_test::StrokesFromMask(truth->masks[3],
                                                                                         truth->names[3], 5)))
                  .ok());

  RunResult r = viewsphere_test::RunViewsphere({"segment", dir, "--scribbles", strokes_path}, WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.err.find("segment: shot 1/18 " + truth->names[0] + ": automatic guess"), std::string::npos)
      << Describe(r);
  EXPECT_NE(r.err.find("segment: cut 18/18 " + truth->names[17]), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("18 masks (co-segmentation"), std::string::npos) << Describe(r);
  double sum = 0.0;
  for (size_t v = 0; v < truth->names.size(); ++v) {
    const cv::Mat mask = cv::imread(dir + "/masks/" + truth->names[v] + ".png", cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(mask.empty()) << truth->names[v];
    sum += MaskIou(mask, truth->masks[v]);
  }
  EXPECT_GE(sum / truth->names.size(), 0.95);
  EXPECT_EQ(nlohmann::json::parse(viewsphere_test::ReadText(dir + "/masks/segment.json"))["strokes"]["shots"], 1);

  r = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "5", "--no-image-colors"}, WithTimeout(240));
  EXPECT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_TRUE(fs::exists(dir + "/hull/hull.ply"));

  viewsphere_test::WriteBytes(strokes_path, R"({"strokes":[{"image":"0099.jpg","label":"object","points":[[1,1]]}]})");
  r = viewsphere_test::RunViewsphere({"segment", dir, "--scribbles", strokes_path}, WithTimeout(120));
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_NE(r.err.find("viewsphere: invalid argument: " + strokes_path + ": stroke 0 (object) names the shot \"0099.jpg\""),
            std::string::npos)
      << Describe(r);
  r = viewsphere_test::RunViewsphere({"segment", temp.Sub("nothing_here")}, WithTimeout(60));
  EXPECT_EQ(r.exit_code, 3) << Describe(r);
}

// The whole silhouette chain of a plain object from the command line, no
// strokes and no dense cloud: automatic masks, the photo hull, `mesh` (which
// takes the hull's surface) and `measure` (which measures the hull and says
// so); the height is the object's.
TEST(SegmentCliTest, ThePlainObjectsChainMeasuresItsHeight) {
  viewsphere_test::TempDir temp;
  const std::string dir = temp.Sub("session");
  StatusOr<segment_test::TruthMasks> truth =
      segment_test::MakePlainSession(dir, SmallSessionOptions(320, 240, 300.0, 12, 6, 1500));
  ASSERT_TRUE(truth.ok()) << truth.status().ToString();
  RunResult r = viewsphere_test::RunViewsphere({"segment", dir}, WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("18 masks (automatic)"), std::string::npos) << Describe(r);
  r = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6", "--photo"}, WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const nlohmann::json hull = nlohmann::json::parse(viewsphere_test::ReadText(dir + "/hull/hull.json"));
  EXPECT_EQ(hull["views"], 18) << hull.dump(1);
  EXPECT_TRUE(hull["inconsistent_masks"].empty()) << hull["inconsistent_masks"].dump();
  EXPECT_TRUE(fs::exists(dir + "/hull/visual_hull.ply"));
  r = viewsphere_test::RunViewsphere({"mesh", dir}, WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("no dense cloud: the hull's surface"), std::string::npos) << Describe(r);
  EXPECT_TRUE(fs::exists(dir + "/mesh/mesh.ply"));
  r = viewsphere_test::RunViewsphere({"measure", dir, "--json"}, WithTimeout(120));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const nlohmann::json measured = nlohmann::json::parse(r.out);
  EXPECT_EQ(measured["points_source"], "hull/hull.ply") << r.out;
  const double height_mm = measured["dimensions_mm"]["height"].get<double>();
  std::printf("plain object, automatic masks, photo hull: height %.1f mm (true %.1f)\n", height_mm,
              truth->object_dimensions_mm.z());
  EXPECT_NEAR(height_mm / truth->object_dimensions_mm.z(), 1.0, 0.05);
}

}  // namespace
}  // namespace viewsphere
