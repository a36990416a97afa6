#include "recon/hull/visual_hull.h"

#include <cmath>
#include <functional>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <open3d/geometry/TriangleMesh.h>

#include "recon/hull/test_util.h"

namespace viewsphere {
namespace {

using ::testing::HasSubstr;

using hull_test::HitsUnitSphere;
using hull_test::Intersects;

// The axis-aligned cube [-0.8, 0.8]^3 (slab test).
bool HitsCube(const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    if (std::abs(d[axis]) < 1e-15) {
      if (std::abs(o[axis]) > 0.8) return false;
      continue;
    }
    double a = (-0.8 - o[axis]) / d[axis], b = (0.8 - o[axis]) / d[axis];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a), t1 = std::min(t1, b);
  }
  return t0 <= t1;
}

// Cameras on three rings (elevations -40°, 0°, 40°) 4 units from the origin,
// looking at it; masks from the object's rays through every pixel centre.
class VisualHullTest : public ::testing::Test {
 protected:
  static constexpr int kSize = 400;
  static constexpr double kFocal = 250.0;

  void MakeViews(const Intersects& object) {
    views_.clear();
    object_ = object;
    const std::vector<std::pair<double, int>> rings = {{-40.0, 8}, {0.0, 12}, {40.0, 8}};
    for (const auto& [elevation_deg, count] : rings) {
      for (int i = 0; i < count; ++i) {
        const double az = (i + 0.37) * 2.0 * M_PI / count, el = elevation_deg * M_PI / 180.0;
        const Eigen::Vector3d eye = 4.0 * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az),
                                                          std::sin(el));
        views_.push_back(
            hull_test::AnalyticView("view" + std::to_string(views_.size()), eye, kSize, kSize, kFocal, object));
      }
    }
  }
  // Inside the hull of the masks as sampled: every view sees an object pixel
  // where `x` projects (the discrete hull the octree carves).
  // A view where `x` falls outside the image says nothing of it.
  bool InDiscreteHull(const Eigen::Vector3d& x) const {
    int seen = 0;
    for (const HullView& view : views_) {
      const Eigen::Vector3d p = view.cam_from_world * x;
      if (p.z() <= 0) continue;
      const double u = kFocal * p.x() / p.z() + 0.5 * kSize, v = kFocal * p.y() / p.z() + 0.5 * kSize;
      if (!(u >= 0 && v >= 0 && u < kSize && v < kSize)) continue;
      ++seen;
      if (view.mask.at<uint8_t>(static_cast<int>(v), static_cast<int>(u)) == 0) return false;
    }
    return seen > 0;
  }
  // Inside the analytic hull: the ray from every camera through `x` hits the object.
  bool InAnalyticHull(const Eigen::Vector3d& x) const {
    for (const HullView& view : views_) {
      const Eigen::Vector3d eye = CameraCenter(view.cam_from_world);
      if (!object_(eye, x - eye)) return false;
    }
    return true;
  }
  // True when the analytic hull's boundary passes within `reach` of `x`
  // (a point of the 5x5x5 grid of spacing reach/2 around it is on each side).
  bool NearAnalyticBoundary(const Eigen::Vector3d& x, double reach) const {
    bool in = false, out = false;
    for (int i = -2; i <= 2; ++i)
      for (int j = -2; j <= 2; ++j)
        for (int k = -2; k <= 2; ++k) {
          (InAnalyticHull(x + 0.5 * reach * Eigen::Vector3d(i, j, k)) ? in : out) = true;
          if (in && out) return true;
        }
    return false;
  }
  double AnalyticHullVolume(double half, int samples) const {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-half, half);
    int inside = 0;
    for (int i = 0; i < samples; ++i) inside += InAnalyticHull(Eigen::Vector3d(u(rng), u(rng), u(rng))) ? 1 : 0;
    return std::pow(2 * half, 3) * inside / samples;
  }
  static HullBox Box(double half) {
    HullBox box;
    box.half_size = Eigen::Vector3d::Constant(half);
    return box;
  }

  // White and black cells are never wrong against the masks, the gray ones
  // lie within one cell (plus the corner rectangle's slack) of the analytic
  // hull's boundary, and the volume is the analytic hull's.
  void CheckAgainstTruth(const VisualHull& hull, double analytic_volume) const {
    std::mt19937 rng(11);
    const double half = hull.root_half_size();
    std::uniform_real_distribution<double> u(-half, half);
    int wrong_white = 0, wrong_black = 0, gray = 0;  // white (empty) in the hull, black (full) outside it
    for (int i = 0; i < 20000; ++i) {
      const Eigen::Vector3d x(u(rng), u(rng), u(rng));
      const HullLabel label = hull.LabelAt(x);
      if (label == HullLabel::kWhite && InDiscreteHull(x)) ++wrong_white;
      if (label == HullLabel::kBlack && !InDiscreteHull(x)) ++wrong_black;
      if (label == HullLabel::kGray) ++gray;
    }
    EXPECT_EQ(wrong_white, 0);
    EXPECT_EQ(wrong_black, 0);
    EXPECT_GT(gray, 0);
    const std::vector<Eigen::Vector3i> cells = hull.GrayCells();
    ASSERT_FALSE(cells.empty());
    int far = 0;
    for (size_t i = 0; i < cells.size(); i += 7) {
      const Eigen::Vector3d center = hull.GridToModel(cells[i].cast<double>() + Eigen::Vector3d::Constant(0.5));
      if (!NearAnalyticBoundary(center, 1.5 * hull.cell_size())) ++far;
    }
    EXPECT_EQ(far, 0) << "gray cells farther than one cell from the analytic hull's boundary";
    EXPECT_NEAR(hull.Volume() / analytic_volume, 1.0, 0.03) << hull.Volume() << " vs " << analytic_volume;
  }
  // The hull at `depth` of the cube [-1.5, 1.5]^3.
  StatusOr<VisualHull> Carve(int depth) const {
    VisualHullOptions options;
    options.max_depth = depth;
    return CarveVisualHull(views_, Box(1.5), options);
  }

  std::vector<HullView> views_;
  Intersects object_;
};

TEST_F(VisualHullTest, SphereGivesTheAnalyticHullWithinOneCell) {
  MakeViews(HitsUnitSphere);
  StatusOr<VisualHull> hull = Carve(6);
  ASSERT_TRUE(hull.ok()) << hull.status().ToString();
  const double analytic = AnalyticHullVolume(1.5, 200000);
  std::printf("sphere: analytic hull %.4f (sphere %.4f), octree %.4f, %lld cells labelled, %.2f s\n", analytic,
              4.0 / 3.0 * M_PI, hull->Volume(), static_cast<long long>(hull->stats().cells_labelled),
              hull->stats().seconds);
  CheckAgainstTruth(*hull, analytic);
  // The hull holds the sphere, and from 28 views it is not much more.
  EXPECT_GE(analytic, 4.0 / 3.0 * M_PI);
  EXPECT_LT(analytic, 1.15 * 4.0 / 3.0 * M_PI);
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d x = 0.99 * Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    ASSERT_NE(hull->LabelAt(x), HullLabel::kWhite) << "a point of the sphere was carved: " << x.transpose();
  }
  // Deeper is finer: the gray shell halves in thickness with each level.
  StatusOr<VisualHull> coarse = Carve(5);
  ASSERT_TRUE(coarse.ok());
  EXPECT_GT(hull->GrayCells().size(), 3 * coarse->GrayCells().size());
}

TEST_F(VisualHullTest, CubeGivesTheAnalyticHullWithinOneCell) {
  MakeViews(HitsCube);
  StatusOr<VisualHull> hull = Carve(6);
  ASSERT_TRUE(hull.ok()) << hull.status().ToString();
  const double analytic = AnalyticHullVolume(1.5, 200000);
  std::printf("cube: analytic hull %.4f (cube %.4f), octree %.4f\n", analytic, std::pow(1.6, 3), hull->Volume());
  CheckAgainstTruth(*hull, analytic);
  EXPECT_GE(analytic, 0.99 * std::pow(1.6, 3));
  // Leaves per depth add up to the octree: every split cell has 8 children.
  int64_t leaves = 0;
  for (const auto& per_label : hull->stats().leaves_per_depth) leaves += per_label[0] + per_label[1] + per_label[2];
  EXPECT_EQ(hull->stats().cells_labelled, 1 + 8 * (leaves - 1) / 7);
  EXPECT_GT(hull->stats().leaves_per_depth[6][static_cast<int>(HullLabel::kGray)], 0);
  EXPECT_EQ(hull->stats().leaves_per_depth[3][static_cast<int>(HullLabel::kGray)], 0);  // gray only at the finest level
}

TEST_F(VisualHullTest, MeshIsWatertightOnTheAnalyticHull) {
  MakeViews(HitsUnitSphere);
  StatusOr<VisualHull> hull = Carve(6);
  ASSERT_TRUE(hull.ok()) << hull.status().ToString();
  StatusOr<HullMesh> mesh = MeshVisualHull(*hull, views_, HullMeshOptions());
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  ASSERT_GT(mesh->mesh->triangles_.size(), 1000u);
  EXPECT_TRUE(mesh->watertight);
  EXPECT_TRUE(mesh->mesh->IsOrientable());
  // Wound outward: the vertex normals point away from the sphere's centre.
  mesh->mesh->ComputeVertexNormals();
  size_t outward = 0;
  for (size_t i = 0; i < mesh->mesh->vertices_.size(); ++i)
    outward += mesh->mesh->vertex_normals_[i].dot(mesh->mesh->vertices_[i]) > 0.0;
  EXPECT_GT(outward, mesh->mesh->vertices_.size() * 99 / 100);
  int far = 0;
  for (size_t i = 0; i < mesh->mesh->vertices_.size(); i += 5)
    if (!NearAnalyticBoundary(mesh->mesh->vertices_[i], hull->cell_size())) ++far;
  EXPECT_EQ(far, 0) << "mesh vertices farther than one cell from the analytic hull's boundary";
  const double analytic = AnalyticHullVolume(1.5, 200000);
  const double volume = std::abs(mesh->mesh->GetVolume());
  std::printf("sphere mesh: %zu vertices, %zu triangles, volume %.4f (analytic hull %.4f), %.2f s\n",
              mesh->mesh->vertices_.size(), mesh->mesh->triangles_.size(), volume, analytic, mesh->seconds);
  EXPECT_NEAR(volume / analytic, 1.0, 0.02);
}

TEST_F(VisualHullTest, ARotatedOffsetBoxCarvesTheSameHull) {
  MakeViews(HitsUnitSphere);
  VisualHullOptions options;
  options.max_depth = 5;
  HullBox box = Box(1.5);
  box.center = Eigen::Vector3d(0.05, -0.1, 0.02);
  box.model_from_box = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  StatusOr<VisualHull> hull = CarveVisualHull(views_, box, options);
  ASSERT_TRUE(hull.ok()) << hull.status().ToString();
  EXPECT_NEAR(hull->Volume() / AnalyticHullVolume(1.5, 100000), 1.0, 0.05);
  EXPECT_EQ(hull->LabelAt(Eigen::Vector3d::Zero()), HullLabel::kBlack);
  EXPECT_EQ(hull->LabelAt(Eigen::Vector3d(1.4, 0, 0)), HullLabel::kWhite);
}

TEST_F(VisualHullTest, BadInputsGiveClearStatuses) {
  MakeViews(HitsUnitSphere);
  views_.resize(3);
  std::vector<HullView> wrong = views_;
  wrong[1].mask = cv::Mat(10, 20, CV_8UC1, cv::Scalar(0));
  StatusOr<VisualHull> hull = CarveVisualHull(wrong, Box(1.5), VisualHullOptions());
  ASSERT_FALSE(hull.ok());
  EXPECT_EQ(hull.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(hull.status().message(), HasSubstr("the mask of view1 is 20x10 but its image is 400x400"));
  wrong = views_;
  wrong[2].mask = cv::Mat(kSize, kSize, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_THAT(CarveVisualHull(wrong, Box(1.5), VisualHullOptions()).status().message(),
              HasSubstr("the mask of view2 is not a one-channel 8-bit image"));
  EXPECT_FALSE(CarveVisualHull({}, Box(1.5), VisualHullOptions()).ok());
  HullBox flat = Box(1.5);
  flat.half_size.z() = 0.0;
  EXPECT_FALSE(CarveVisualHull(views_, flat, VisualHullOptions()).ok());
  HullBox mirrored = Box(1.5);
  mirrored.model_from_box(0, 0) = -1.0;
  EXPECT_THAT(CarveVisualHull(views_, mirrored, VisualHullOptions()).status().message(), HasSubstr("right-handed"));
  VisualHullOptions deep;
  deep.max_depth = 11;
  EXPECT_FALSE(CarveVisualHull(views_, Box(1.5), deep).ok());
  // Masks that see no object carve everything away: no surface to mesh.
  for (HullView& view : views_) view.mask.setTo(0);
  StatusOr<VisualHull> empty = CarveVisualHull(views_, Box(1.5), VisualHullOptions());
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(empty->Volume(), 0.0);
  StatusOr<HullMesh> mesh = MeshVisualHull(*empty, views_, HullMeshOptions());
  EXPECT_EQ(mesh.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(mesh.status().message(), HasSubstr("no surface cell"));
}

}  // namespace
}  // namespace viewsphere
