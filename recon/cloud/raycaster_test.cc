#include "recon/cloud/raycaster.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/geometry.h"
#include "recon/cloud/surface_mesh.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

TEST(MeshRaycasterTest, SegmentsAndRaysAgainstASphere) {
  const auto sphere = open3d::geometry::TriangleMesh::CreateSphere(1.0, 40);
  StatusOr<std::unique_ptr<MeshRaycaster>> caster = MeshRaycaster::Create(sphere->vertices_, sphere->triangles_);
  ASSERT_TRUE(caster.ok()) << caster.status().ToString();
  const Eigen::Vector3d from(0.0, 0.0, -5.0);
  EXPECT_NEAR((*caster)->FirstHit(from, Eigen::Vector3d::UnitZ(), 100.0), 4.0, 0.01);
  EXPECT_LT((*caster)->FirstHit(from, Eigen::Vector3d::UnitZ(), 3.0), 0.0);  // stops short of it
  EXPECT_LT((*caster)->FirstHit(Eigen::Vector3d(2.0, 0.0, -5.0), Eigen::Vector3d::UnitZ(), 100.0), 0.0);
  EXPECT_TRUE((*caster)->Occluded(from, Eigen::Vector3d(0.0, 0.0, 10.0)));   // through the sphere
  EXPECT_FALSE((*caster)->Occluded(from, Eigen::Vector3d(0.0, 0.0, 3.0)));   // ends before it
  EXPECT_FALSE((*caster)->Occluded(Eigen::Vector3d(1.5, 0.0, -5.0), Eigen::Vector3d(0.0, 0.0, 10.0)));  // beside it
  // From just off the surface outward: nothing in the way.
  EXPECT_FALSE((*caster)->Occluded(Eigen::Vector3d(0.0, 0.0, 1.001), Eigen::Vector3d(0.0, 0.0, 5.0)));
  EXPECT_TRUE((*caster)->Occluded(Eigen::Vector3d(0.0, 0.0, 1.001), Eigen::Vector3d(0.0, 0.0, -5.0)));
  EXPECT_EQ(MeshRaycaster::Create(sphere->vertices_, {Eigen::Vector3i(0, 1, 99999)}).status().code(),
            StatusCode::kInvalidArgument);
}

// The mesh's colours take no view a vertex is hidden from: a small quad
// hovers over the middle of a large one; camera A (red image) looks straight
// down and sees the large quad's centre only through the small one, camera B
// (blue image) sees it from the side. The centre must be blue: with the
// occlusion test blind (Open3D's ray casts on this Embree) A's better angle
// made it mostly red.
TEST(MeshRaycasterTest, MeshColoursSkipTheViewAVertexIsHiddenFrom) {
  open3d::geometry::TriangleMesh mesh;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) mesh.vertices_.emplace_back(c - 1.0, r - 1.0, 0.0);  // vertex 4 = the centre
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c) {
      const int a = 3 * r + c;
      mesh.triangles_.emplace_back(a, a + 1, a + 4);
      mesh.triangles_.emplace_back(a, a + 4, a + 3);
    }
  const int base = static_cast<int>(mesh.vertices_.size());
  for (const auto& [x, y] : std::vector<std::pair<double, double>>{{-0.3, -0.3}, {0.3, -0.3}, {0.3, 0.3}, {-0.3, 0.3}})
    mesh.vertices_.emplace_back(x, y, 1.0);
  mesh.triangles_.emplace_back(base, base + 1, base + 2);
  mesh.triangles_.emplace_back(base, base + 2, base + 3);
  mesh.vertex_normals_.assign(mesh.vertices_.size(), Eigen::Vector3d::UnitZ());
  mesh.vertex_colors_.assign(mesh.vertices_.size(), Eigen::Vector3d::Constant(0.5));

  const fs::path dir = fs::temp_directory_path() / ("vs_raycaster_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  CameraIntrinsics camera;
  camera.model = "PINHOLE";
  camera.width = 100;
  camera.height = 100;
  camera.params = {40.0, 40.0, 50.0, 50.0};
  std::vector<ColorView> views;
  for (const auto& [name, eye, bgr] :
       std::vector<std::tuple<std::string, Eigen::Vector3d, cv::Scalar>>{
           {"a.png", Eigen::Vector3d(0.0, 0.0, 3.0), cv::Scalar(0, 0, 255)},
           {"b.png", Eigen::Vector3d(2.5, 0.0, 2.5), cv::Scalar(255, 0, 0)}}) {
    const std::string path = (dir / name).string();
    ASSERT_TRUE(cv::imwrite(path, cv::Mat(100, 100, CV_8UC3, bgr)));
    const Eigen::Vector3d up = eye.x() == 0.0 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitZ();
    views.push_back({LookAt(eye, Eigen::Vector3d::Zero(), up), camera, path});
  }
  MeshOptions options;
  MeshReport report;
  const Status colored = ColorMeshFromViews(&mesh, views, options, &report);
  fs::remove_all(dir);
  ASSERT_TRUE(colored.ok()) << colored.ToString();
  const Eigen::Vector3d centre = mesh.vertex_colors_[4];  // RGB in [0, 1]
  EXPECT_GT(centre.z(), 0.95) << centre.transpose();
  EXPECT_LT(centre.x(), 0.05) << centre.transpose() << ": coloured from the view it is hidden from";
  // The small quad itself is seen by A straight on: mostly A's red.
  EXPECT_GT(mesh.vertex_colors_[static_cast<size_t>(base)].x(), 0.5);
}

}  // namespace
}  // namespace viewsphere
