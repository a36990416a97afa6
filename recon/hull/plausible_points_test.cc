// Known answers for the plausible points (seed 000): a textured unit sphere
// seen by 24 synthetic cameras, its dense cloud sampled on the true surface
// with a cap cut away. The points filled into the cap lie on the sphere;
// points the views disagree on are rejected; occlusion by depth maps and by
// the hull agree with the true visibility.
#include "recon/hull/plausible_points.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgproc.hpp>

#include "recon/hull/test_util.h"

namespace viewsphere {
namespace {

double HitSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  const double a = d.squaredNorm(), b = 2.0 * o.dot(d), c = o.squaredNorm() - 1.0;
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return -1.0;
  const double t = (-b - std::sqrt(disc)) / (2 * a);
  return t > 0 ? t : -1.0;
}

cv::Vec3b Texture(const Eigen::Vector3d& x) {
  const double k = 2.0 * M_PI / 1.0;
  auto channel = [](double phase) { return static_cast<uint8_t>(std::lround(128.0 + 90.0 * std::sin(phase))); };
  return cv::Vec3b(channel(k * (x.x() + 0.6 * x.y() + 0.3 * x.z())), channel(k * (0.5 * x.x() - x.y() + 0.7 * x.z()) + 1.0),
                   channel(k * (-0.4 * x.x() + 0.3 * x.y() + x.z()) + 2.0));
}

// The hole: the cap within 25 degrees of this direction.
const Eigen::Vector3d kHoleAxis = Eigen::Vector3d(1.0, 0.2, 0.3).normalized();
constexpr double kHoleDegrees = 25.0;
const double kHoleCos = std::cos(kHoleDegrees * M_PI / 180.0);
bool InHole(const Eigen::Vector3d& x) { return x.normalized().dot(kHoleAxis) > kHoleCos; }

// Fibonacci points on the unit sphere.
std::vector<Eigen::Vector3d> SpherePoints(int count) {
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < count; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / count, r = std::sqrt(1.0 - z * z), phi = i * M_PI * (3.0 - std::sqrt(5.0));
    out.emplace_back(r * std::cos(phi), r * std::sin(phi), z);
  }
  return out;
}

class PlausiblePointsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    views_ = new std::vector<HullView>();
    depth_maps_ = new std::vector<HullDepthMap>();
    const double elevations[] = {-35.0, 0.0, 30.0, 60.0};
    for (int ring = 0; ring < 4; ++ring)
      for (int k = 0; k < 6; ++k) {
        const double az = (k + 0.5 * ring) * M_PI / 3.0, el = elevations[ring] * M_PI / 180.0;
        const Eigen::Vector3d eye =
            4.0 * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
        views_->push_back(hull_test::TexturedAnalyticView("view" + std::to_string(views_->size()), eye, 320, 320,
                                                          400.0, HitSphere, Texture, cv::Vec3b(40, 40, 40)));
        // Its depth map: camera z of the sphere where a pixel centre's ray hits it.
        const HullView& view = views_->back();
        HullDepthMap map{view.camera, view.cam_from_world, cv::Mat(320, 320, CV_32FC1, cv::Scalar(0.0f))};
        const Eigen::Matrix3d world_from_cam = view.cam_from_world.rotation.conjugate().toRotationMatrix();
        for (int r = 0; r < 320; ++r)
          for (int c = 0; c < 320; ++c) {
            const Eigen::Vector3d ray((c + 0.5 - 160.0) / 400.0, (r + 0.5 - 160.0) / 400.0, 1.0);
            const double t = HitSphere(eye, world_from_cam * ray);
            if (t > 0) map.depth.at<float>(r, c) = static_cast<float>(t);  // ray has z = 1 in the camera
          }
        depth_maps_->push_back(std::move(map));
      }
    HullBox box;
    box.half_size = Eigen::Vector3d::Constant(1.3);
    VisualHullOptions options;
    options.max_depth = 6;  // cells of 2.6 / 64 = 0.041
    StatusOr<VisualHull> hull = CarveVisualHull(*views_, box, options);
    ASSERT_TRUE(hull.ok()) << hull.status().ToString();
    hull_ = new VisualHull(std::move(*hull));
    grid_ = new HullGrid(*hull_);
    // The dense cloud: the true surface, every 0.02, less the hole.
    dense_ = new open3d::geometry::PointCloud();
    for (const Eigen::Vector3d& x : SpherePoints(30000)) {
      if (InHole(x)) continue;
      dense_->points_.push_back(x);
      dense_->normals_.push_back(x);
      const cv::Vec3b bgr = Texture(x);
      dense_->colors_.push_back(Eigen::Vector3d(bgr[2], bgr[1], bgr[0]) / 255.0);
    }
  }
  static void TearDownTestSuite() {
    delete dense_;
    delete grid_;
    delete hull_;
    delete depth_maps_;
    delete views_;
  }
  static std::vector<HullView>* views_;
  static std::vector<HullDepthMap>* depth_maps_;
  static VisualHull* hull_;
  static HullGrid* grid_;
  static open3d::geometry::PointCloud* dense_;
};
std::vector<HullView>* PlausiblePointsTest::views_ = nullptr;
std::vector<HullDepthMap>* PlausiblePointsTest::depth_maps_ = nullptr;
VisualHull* PlausiblePointsTest::hull_ = nullptr;
HullGrid* PlausiblePointsTest::grid_ = nullptr;
open3d::geometry::PointCloud* PlausiblePointsTest::dense_ = nullptr;

TEST_F(PlausiblePointsTest, FillsTheHoleWithPointsOnTheTrueSurface) {
  for (bool with_depth : {false, true}) {
    SCOPED_TRACE(with_depth ? "occlusion by the depth maps" : "occlusion by the hull");
    StatusOr<PlausiblePoints> filled = FillPlausiblePoints(
        *grid_, *views_, with_depth ? *depth_maps_ : std::vector<HullDepthMap>(), *dense_, PlausiblePointsOptions());
    ASSERT_TRUE(filled.ok()) << filled.status().ToString();
    const PlausiblePointsStats& stats = filled->stats;
    const double cell = hull_->cell_size();
    const open3d::geometry::PointCloud& added = *filled->added;
    int near_surface = 0, in_hole = 0;
    double worst = 0.0;
    for (const Eigen::Vector3d& x : added.points_) {
      const double off = std::abs(x.norm() - 1.0);
      worst = std::max(worst, off);
      near_surface += off < 1.0 * cell;
      in_hole += x.normalized().dot(kHoleAxis) > std::cos((kHoleDegrees + 5.0 * cell * 180.0 / M_PI) * M_PI / 180.0);
    }
    std::printf("%s: %lld shell cells, %lld in holes, %lld candidates, %lld kept (%d within a cell of the sphere, "
                "worst %.2f cells), %lld merged, %.2f s\n",
                with_depth ? "depth maps" : "hull", static_cast<long long>(stats.shell_cells),
                static_cast<long long>(stats.hole_cells), static_cast<long long>(stats.candidates),
                static_cast<long long>(stats.plausible), near_surface, worst / cell,
                static_cast<long long>(stats.merged_points), stats.seconds);
    EXPECT_EQ(stats.views_with_depth, with_depth ? 24 : 0);
    ASSERT_GT(added.points_.size(), 100u);
    // Only in the hole (or within the hole radius and a cell of its rim), and on the
    // true surface. With the depth maps (measured: all within 0.72 cells): 95 %
    // within a cell (0.041), all within 1.5. By the hull alone, which lets only
    // the nearly frontal views see a point deep in the shell (measured: 90 %
    // within a cell, the worst at 1.99): 85 % within a cell, all within 2.5.
    EXPECT_EQ(in_hole, static_cast<int>(added.points_.size()));
    EXPECT_GT(near_surface, (with_depth ? 0.95 : 0.85) * added.points_.size());
    EXPECT_LT(worst, (with_depth ? 1.5 : 2.5) * cell);
    // The hole is covered: every true point of the cap has a filled point
    // within two cells.
    open3d::geometry::KDTreeFlann tree(added);
    int covered = 0, cap = 0;
    for (const Eigen::Vector3d& x : SpherePoints(30000)) {
      if (x.dot(kHoleAxis) < std::cos(20.0 * M_PI / 180.0)) continue;
      ++cap;
      std::vector<int> index;
      std::vector<double> d2;
      covered += tree.SearchRadius(x, 2.0 * cell, index, d2) > 0;
    }
    EXPECT_GT(covered, 0.95 * cap) << covered << " of " << cap;
    // Colours and normals: the texture's, facing out.
    ASSERT_EQ(added.colors_.size(), added.points_.size());
    ASSERT_EQ(added.normals_.size(), added.points_.size());
    int outward = 0;
    for (size_t i = 0; i < added.points_.size(); ++i) outward += added.normals_[i].dot(added.points_[i].normalized()) > 0.7;
    EXPECT_GT(outward, 0.9 * added.points_.size());
    // Merged with the dense cloud on a grid of its point spacing.
    EXPECT_GT(filled->merged->points_.size(), added.points_.size());
    EXPECT_LT(filled->merged->points_.size(), dense_->points_.size() + added.points_.size());
    EXPECT_TRUE(filled->merged->HasColors() && filled->merged->HasNormals());
  }
}

TEST_F(PlausiblePointsTest, PointsTheViewsDisagreeOnAreRejected) {
  StatusOr<PlausibilityTest> test = PlausibilityTest::Make(*grid_, *views_, *depth_maps_, PlausiblePointsOptions());
  ASSERT_TRUE(test.ok()) << test.status().ToString();
  const Eigen::Vector3d on_surface = kHoleAxis;
  const Plausibility good = test->Evaluate(on_surface);
  EXPECT_GE(good.visible, 5);
  EXPECT_EQ(good.agreeing, good.visible);
  // Three cells below the surface the depth maps hide it from every view.
  const Plausibility deep = test->Evaluate((1.0 - 3.0 * hull_->cell_size()) * kHoleAxis);
  std::printf("on the surface: %d of %d views agree; three cells deep: %d of %d\n", good.agreeing, good.visible,
              deep.agreeing, deep.visible);
  EXPECT_EQ(deep.visible, 0);
  EXPECT_LT(deep.plausibility, 0.75);

  // The surface point again, in views of which nearly half show another
  // colour there: the views disagree and the point is rejected.
  std::vector<HullView> painted = *views_;
  int changed = 0;
  for (HullView& view : painted) {
    const Eigen::Vector3d eye = view.cam_from_world.Inverse().translation;
    if ((eye - on_surface).dot(on_surface) <= 0.0 || changed >= (good.visible - 1) / 2) continue;
    const Eigen::Vector3d x = view.cam_from_world * on_surface;
    view.image = view.image.clone();
    cv::circle(view.image, cv::Point2d(400.0 * x.x() / x.z() + 160.0, 400.0 * x.y() / x.z() + 160.0), 6,
               cv::Scalar(255, 0, 255), cv::FILLED);
    ++changed;
  }
  StatusOr<PlausibilityTest> painted_test = PlausibilityTest::Make(*grid_, painted, *depth_maps_, PlausiblePointsOptions());
  ASSERT_TRUE(painted_test.ok());
  const Plausibility bad = painted_test->Evaluate(on_surface);
  std::printf("painted in %d views: %d of %d agree\n", changed, bad.agreeing, bad.visible);
  EXPECT_EQ(bad.visible, good.visible);
  EXPECT_LT(bad.plausibility, 0.75);

  // In a fill, the painted patch stays empty.
  StatusOr<PlausiblePoints> filled = FillPlausiblePoints(*grid_, painted, *depth_maps_, *dense_, PlausiblePointsOptions());
  ASSERT_TRUE(filled.ok());
  for (const Eigen::Vector3d& x : filled->added->points_) EXPECT_GT((x - on_surface).norm(), 0.02);
}

TEST_F(PlausiblePointsTest, OcclusionByDepthMapsAndByTheHullMatchesTheTruth) {
  StatusOr<PlausibilityTest> by_depth = PlausibilityTest::Make(*grid_, *views_, *depth_maps_, PlausiblePointsOptions());
  StatusOr<PlausibilityTest> by_hull = PlausibilityTest::Make(*grid_, *views_, {}, PlausiblePointsOptions());
  ASSERT_TRUE(by_depth.ok() && by_hull.ok());
  // Views clearly in front of a point (more than 15 degrees above its
  // horizon) must see it, views behind it must not; at the limb either is right.
  int decisive = 0, depth_wrong = 0, hull_wrong = 0;
  for (const Eigen::Vector3d& x : SpherePoints(200)) {
    const Plausibility depth = by_depth->Evaluate(x), hull = by_hull->Evaluate(x);
    for (size_t v = 0; v < views_->size(); ++v) {
      const Eigen::Vector3d eye = (*views_)[v].cam_from_world.Inverse().translation;
      const double facing = (eye - x).normalized().dot(x);
      if (facing > -0.02 && facing < std::sin(15.0 * M_PI / 180.0)) continue;
      ++decisive;
      const bool sees = facing > 0.0;
      auto listed = [&](const Plausibility& p) {
        return std::find(p.seen_by.begin(), p.seen_by.end(), static_cast<int>(v)) != p.seen_by.end();
      };
      depth_wrong += listed(depth) != sees;
      hull_wrong += listed(hull) != sees;
    }
  }
  std::printf("visibility of 200 surface points: %d decisive view pairs, %d wrong by the depth maps, %d by the hull\n",
              decisive, depth_wrong, hull_wrong);
  EXPECT_GT(decisive, 3000);
  EXPECT_LE(depth_wrong, 0.01 * decisive);
  EXPECT_LE(hull_wrong, 0.03 * decisive);
}

TEST_F(PlausiblePointsTest, BadInputsAreRefused) {
  std::vector<HullDepthMap> too_few(depth_maps_->begin(), depth_maps_->begin() + 3);
  StatusOr<PlausiblePoints> r = FillPlausiblePoints(*grid_, *views_, too_few, *dense_, PlausiblePointsOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  std::vector<HullDepthMap> wrong = *depth_maps_;
  wrong[7].depth = cv::Mat(10, 10, CV_32FC1, cv::Scalar(1.0f));
  r = FillPlausiblePoints(*grid_, *views_, wrong, *dense_, PlausiblePointsOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("view7"), std::string::npos) << r.status().ToString();
  std::vector<HullView> no_image = *views_;
  no_image[4].image = cv::Mat();
  r = FillPlausiblePoints(*grid_, no_image, {}, *dense_, PlausiblePointsOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("view4"), std::string::npos) << r.status().ToString();
  PlausiblePointsOptions options;
  options.min_plausibility = 0.0;
  EXPECT_EQ(FillPlausiblePoints(*grid_, *views_, {}, *dense_, options).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(PlausiblePointsTest, JitterIsSeededAndKeepsPointsOnTheSurface) {
  PlausiblePointsOptions options;
  options.jitter_rounds = 3;
  StatusOr<PlausiblePoints> a = FillPlausiblePoints(*grid_, *views_, {}, *dense_, options);
  StatusOr<PlausiblePoints> b = FillPlausiblePoints(*grid_, *views_, {}, *dense_, options);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->added->points_.size(), b->added->points_.size());
  for (size_t i = 0; i < a->added->points_.size(); ++i) EXPECT_EQ(a->added->points_[i], b->added->points_[i]);
  EXPECT_GT(a->stats.jitter_moves, 0);
  int near_surface = 0;
  for (const Eigen::Vector3d& x : a->added->points_) near_surface += std::abs(x.norm() - 1.0) < hull_->cell_size();
  EXPECT_GT(near_surface, 0.85 * a->added->points_.size());
}

}  // namespace
}  // namespace viewsphere
