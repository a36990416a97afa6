// Known answers for the photo hull (seed 003): a textured box with a square
// pit in its top face, seen by 24 synthetic cameras. No silhouette reveals
// the pit, so the visual hull is the whole box; the colours do, and the
// photo hull carves into it without cutting into the solid.
#include "recon/hull/photo_hull.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgproc.hpp>

#include "recon/hull/test_util.h"

namespace viewsphere {
namespace {

using hull_test::RayBox;

// The solid: the box [-0.8, 0.8]^3 less the pit [-0.4, 0.4]^2 x [0.4, 0.8].
const Eigen::Vector3d kBoxLo(-0.8, -0.8, -0.8), kBoxHi(0.8, 0.8, 0.8);
const Eigen::Vector3d kPitLo(-0.4, -0.4, 0.4), kPitHi(0.4, 0.4, 1.5);  // open above the top face
constexpr double kTrueVolume = 1.6 * 1.6 * 1.6 - 0.8 * 0.8 * 0.4;

double HitPittedBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double a0 = 0, a1 = 0, b0 = 0, b1 = 0;
  if (!RayBox(o, d, kBoxLo, kBoxHi, &a0, &a1) || a1 <= 0.0) return -1.0;
  const bool pit = RayBox(o, d, kPitLo, kPitHi, &b0, &b1);
  if (!pit || a0 < b0 || a0 > b1) return a0;  // enters the box outside the pit
  return b1 < a1 ? b1 : -1.0;                 // enters through the pit: hits its floor or wall
}

// How deep a point lies inside the solid (negative outside).
double DepthInside(const Eigen::Vector3d& x) {
  const double in_box = std::min((x - kBoxLo).minCoeff(), (kBoxHi - x).minCoeff());
  const Eigen::Vector3d outside_pit = (kPitLo - x).cwiseMax(x - kPitHi);
  const double to_pit = outside_pit.maxCoeff() < 0.0 ? outside_pit.maxCoeff() : outside_pit.cwiseMax(0.0).norm();
  return std::min(in_box, to_pit);
}

bool InPit(const Eigen::Vector3d& x) { return x.head<2>().cwiseAbs().maxCoeff() < 0.4 && x.z() > 0.4 && x.z() < 0.8; }

// A solid texture: every face, the pit's floor and walls included, varies in
// colour with a period of 1 (32 cells of the test's grid), slowly enough that
// a cell's footprint on the surface is nearly one colour.
cv::Vec3b Texture(const Eigen::Vector3d& x) {
  const double k = 2.0 * M_PI / 1.0;
  auto channel = [](double phase) { return static_cast<uint8_t>(std::lround(128.0 + 90.0 * std::sin(phase))); };
  return cv::Vec3b(channel(k * (x.x() + 0.6 * x.y() + 0.3 * x.z())), channel(k * (0.5 * x.x() - x.y() + 0.7 * x.z()) + 1.0),
                   channel(k * (-0.4 * x.x() + 0.3 * x.y() + x.z()) + 2.0));
}

std::vector<HullView> PittedBoxViews() {
  std::vector<HullView> views;
  const double elevations[] = {-25.0, 30.0, 55.0, 78.0};
  for (int ring = 0; ring < 4; ++ring)
    for (int k = 0; k < 6; ++k) {
      const double az = (k + 0.5 * ring) * M_PI / 3.0, el = elevations[ring] * M_PI / 180.0;
      const Eigen::Vector3d eye = 4.0 * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      views.push_back(hull_test::TexturedAnalyticView("view" + std::to_string(views.size()), eye, 320, 320, 400.0,
                                                      HitPittedBox, Texture, cv::Vec3b(40, 40, 40)));
    }
  return views;
}

class PhotoHullTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    views_ = new std::vector<HullView>(PittedBoxViews());
    HullBox box;
    box.half_size = Eigen::Vector3d::Constant(1.0);
    VisualHullOptions options;
    options.max_depth = 6;  // cells of 1/32
    StatusOr<VisualHull> hull = CarveVisualHull(*views_, box, options);
    ASSERT_TRUE(hull.ok()) << hull.status().ToString();
    hull_ = new VisualHull(std::move(*hull));
  }
  static void TearDownTestSuite() {
    delete hull_;
    delete views_;
  }
  static std::vector<HullView>* views_;
  static VisualHull* hull_;
};
std::vector<HullView>* PhotoHullTest::views_ = nullptr;
VisualHull* PhotoHullTest::hull_ = nullptr;

TEST_F(PhotoHullTest, CarvesIntoThePitTheSilhouettesCannotSee) {
  const double visual = hull_->Volume();
  // The silhouettes do not see the pit: the visual hull holds the whole box
  // (and more: 24 views leave wedges along its edges), the pit's middle included.
  EXPECT_GT(visual, 1.6 * 1.6 * 1.6);
  EXPECT_EQ(hull_->LabelAt(Eigen::Vector3d(0.0, 0.0, 0.6)), HullLabel::kBlack);

  StatusOr<PhotoHull> photo = CarvePhotoHull(*hull_, *views_, PhotoHullOptions());
  ASSERT_TRUE(photo.ok()) << photo.status().ToString();
  const PhotoHullStats& stats = photo->stats;
  std::string per_sweep;
  for (int64_t carved : stats.carved_per_sweep) per_sweep += " " + std::to_string(carved);
  std::printf("visual hull %.4f, photo hull %.4f, true %.4f; %lld cells carved in %d sweeps (%s), %.2f s, %lld kept "
              "by the silhouettes\n",
              visual, stats.volume_after, kTrueVolume, static_cast<long long>(stats.carved), stats.sweeps,
              per_sweep.c_str(), stats.seconds, static_cast<long long>(stats.kept_by_silhouettes));
  EXPECT_EQ(stats.sweeps, static_cast<int>(stats.carved_per_sweep.size()));
  EXPECT_EQ(stats.carved_per_sweep.back(), 0);  // it converged
  EXPECT_EQ(static_cast<size_t>(stats.carved), photo->grid.carved_count());
  EXPECT_DOUBLE_EQ(stats.volume_after, photo->grid.Volume());

  // Toward the truth: the excess over the true volume at least halved
  // (measured: 0.653 -> 0.166), and the photo hull still holds the solid.
  EXPECT_LT(stats.volume_after - kTrueVolume, 0.5 * (visual - kTrueVolume));
  EXPECT_GT(stats.volume_after, kTrueVolume - 0.05);

  // No cell of the solid carved beyond one cell: every carved cell's centre
  // is outside the solid or within a cell of its surface.
  const double cell = hull_->cell_size();
  int deep = 0, in_pit = 0, pit_cells = 0;
  double deepest = -1.0;
  for (const Eigen::Vector3i& g : photo->grid.CarvedCells()) {
    const Eigen::Vector3d x = photo->grid.CellCenter(g);
    const double depth = DepthInside(x);
    deepest = std::max(deepest, depth);
    deep += depth > cell;
    in_pit += InPit(x);
  }
  for (int x = 0; x < photo->grid.size(); ++x)
    for (int y = 0; y < photo->grid.size(); ++y)
      for (int z = 0; z < photo->grid.size(); ++z) pit_cells += InPit(photo->grid.CellCenter(Eigen::Vector3i(x, y, z)));
  std::printf("carved: %d of the pit's %d cells, deepest centre %.3f cells inside the solid\n", in_pit, pit_cells,
              deepest / cell);
  EXPECT_EQ(deep, 0) << "deepest carved centre " << deepest / cell << " cells inside";
  // Most of the pit (measured: 77 %); what is left lines its floor and walls,
  // where nearby points of the slowly varying texture look alike.
  EXPECT_GT(in_pit, 0.6 * pit_cells);
}

TEST_F(PhotoHullTest, ItsMeshIsClosedAndHoldsThePit) {
  StatusOr<PhotoHull> photo = CarvePhotoHull(*hull_, *views_, PhotoHullOptions());
  ASSERT_TRUE(photo.ok()) << photo.status().ToString();
  StatusOr<HullMesh> mesh = MeshHullGrid(photo->grid, *views_, HullMeshOptions());
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  EXPECT_TRUE(mesh->watertight);
  EXPECT_TRUE(mesh->mesh->IsWatertight());
  const double volume = mesh->mesh->GetVolume();
  std::printf("photo hull mesh: %zu triangles, volume %.4f (grid %.4f, true %.4f)\n", mesh->mesh->triangles_.size(),
              volume, photo->stats.volume_after, kTrueVolume);
  // Within 2.5 % of the cells' volume (measured: +2.1 %; the visual hull's
  // mesh is +0.7 % over its cells).
  EXPECT_NEAR(volume, photo->stats.volume_after, 0.1);
  // The mesh dips into the pit: its top over the pit's middle is below the
  // top face, above the pit's floor.
  double top_in_pit = -1.0;
  for (const Eigen::Vector3d& v : mesh->mesh->vertices_)
    if (std::abs(v.x()) < 0.2 && std::abs(v.y()) < 0.2) top_in_pit = std::max(top_in_pit, v.z());
  std::printf("top of the mesh over the pit's middle: %.3f (top face 0.8, floor 0.4)\n", top_in_pit);
  EXPECT_LT(top_in_pit, 0.8 - 3 * hull_->cell_size());
  EXPECT_GT(top_in_pit, 0.4 - hull_->cell_size());

  // The visual hull's mesh, through the same code, has no pit and is larger.
  StatusOr<HullMesh> visual = MeshVisualHull(*hull_, *views_, HullMeshOptions());
  ASSERT_TRUE(visual.ok()) << visual.status().ToString();
  EXPECT_TRUE(visual->watertight);
  EXPECT_NEAR(visual->mesh->GetVolume(), hull_->Volume(), 0.1);
  EXPECT_LT(volume, visual->mesh->GetVolume() - 0.3);
}

TEST_F(PhotoHullTest, AUniformlyColouredBoxKeepsItsVisualHull) {
  // Without texture the colours cannot tell the pit from the lid over it:
  // nothing is carved (the photo hull's known limit on plain objects).
  std::vector<HullView> plain;
  for (const HullView& view : *views_) {
    HullView p = view;
    p.image = view.image.clone();
    p.image.setTo(cv::Scalar(30, 140, 200), view.mask);
    plain.push_back(std::move(p));
  }
  StatusOr<PhotoHull> photo = CarvePhotoHull(*hull_, plain, PhotoHullOptions());
  ASSERT_TRUE(photo.ok()) << photo.status().ToString();
  EXPECT_EQ(photo->stats.carved, 0);
  EXPECT_EQ(photo->stats.sweeps, 1);
  EXPECT_DOUBLE_EQ(photo->stats.volume_after, hull_->Volume());
}

TEST_F(PhotoHullTest, BadInputsAreRefusedNamingTheView) {
  std::vector<HullView> views = *views_;
  views[5].image = cv::Mat();
  StatusOr<PhotoHull> photo = CarvePhotoHull(*hull_, views, PhotoHullOptions());
  ASSERT_FALSE(photo.ok());
  EXPECT_EQ(photo.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(photo.status().message().find("view5"), std::string::npos) << photo.status().ToString();

  views = *views_;
  cv::cvtColor(views[2].image, views[2].image, cv::COLOR_BGR2GRAY);
  photo = CarvePhotoHull(*hull_, views, PhotoHullOptions());
  ASSERT_FALSE(photo.ok());
  EXPECT_NE(photo.status().message().find("view2"), std::string::npos) << photo.status().ToString();

  PhotoHullOptions options;
  options.min_views = 1;
  EXPECT_EQ(CarvePhotoHull(*hull_, *views_, options).status().code(), StatusCode::kInvalidArgument);
  options = PhotoHullOptions();
  options.max_color_stddev = 0.0;
  EXPECT_EQ(CarvePhotoHull(*hull_, *views_, options).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(CarvePhotoHull(*hull_, {}, PhotoHullOptions()).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
