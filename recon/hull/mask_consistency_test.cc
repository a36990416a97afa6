#include "recon/hull/mask_consistency.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "recon/hull/test_util.h"

namespace viewsphere {
namespace {

// A unit sphere seen by 16 cameras on two rings, 200x200 masks.
std::vector<HullView> SphereViews() {
  std::vector<HullView> views;
  for (const auto& [elevation_deg, count] : std::vector<std::pair<double, int>>{{10.0, 10}, {45.0, 6}}) {
    for (int i = 0; i < count; ++i) {
      const double az = (i + 0.2) * 2.0 * M_PI / count, el = elevation_deg * M_PI / 180.0;
      const Eigen::Vector3d eye =
          4.0 * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      views.push_back(hull_test::AnalyticView("view" + std::to_string(views.size()), eye, 200, 200, 130.0,
                                              hull_test::HitsUnitSphere));
    }
  }
  return views;
}

HullBox Box() {
  HullBox box;
  box.half_size = Eigen::Vector3d::Constant(1.5);
  return box;
}

// Right masks are all consistent; one mask with its left half painted
// background (a wrong background stroke) is named, and only it; a mask that
// also claims the background is told by its excess, not by a cut.
TEST(MaskConsistencyTest, AWrongMaskIsNamedAndOnlyIt) {
  std::vector<HullView> views = SphereViews();
  StatusOr<std::vector<MaskConsistency>> right = CheckMaskConsistency(views, Box(), MaskConsistencyOptions());
  ASSERT_TRUE(right.ok()) << right.status().ToString();
  ASSERT_EQ(right->size(), views.size());
  for (const MaskConsistency& c : *right) {
    EXPECT_TRUE(c.checked) << c.name;
    EXPECT_TRUE(c.consistent) << c.name << " cut " << c.cut_fraction;
    EXPECT_LT(c.cut_fraction, 0.15) << c.name;
    EXPECT_LT(c.excess_fraction, 0.05) << c.name;
  }
  std::vector<HullView> wrong = views;
  wrong[3].mask.colRange(0, 100).setTo(0);  // half the object painted background
  wrong[7].mask.rowRange(0, 40).setTo(255);  // a band of background taken for object
  StatusOr<std::vector<MaskConsistency>> checked = CheckMaskConsistency(wrong, Box(), MaskConsistencyOptions());
  ASSERT_TRUE(checked.ok()) << checked.status().ToString();
  for (size_t v = 0; v < wrong.size(); ++v) {
    const MaskConsistency& c = (*checked)[v];
    if (v == 3) {
      EXPECT_FALSE(c.consistent);
      EXPECT_GT(c.cut_fraction, 0.35) << c.name;
    } else {
      EXPECT_TRUE(c.consistent) << c.name << " cut " << c.cut_fraction;
    }
  }
  EXPECT_GT((*checked)[7].excess_fraction, 0.3);
}

TEST(MaskConsistencyTest, TooFewViewsSayNothingAndBadOptionsAreRefused) {
  std::vector<HullView> views = SphereViews();
  views.resize(3);
  StatusOr<std::vector<MaskConsistency>> few = CheckMaskConsistency(views, Box(), MaskConsistencyOptions());
  ASSERT_TRUE(few.ok());
  for (const MaskConsistency& c : *few) EXPECT_FALSE(c.checked);
  MaskConsistencyOptions bad;
  bad.max_cut_fraction = 1.5;
  EXPECT_EQ(CheckMaskConsistency(views, Box(), bad).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
