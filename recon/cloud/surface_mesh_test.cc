// Poisson surfaces of known shapes: a sampled sphere (normals estimated and
// oriented toward the cameras) and the synthetic world's object, measured
// against the true surface; refusals for empty and tiny clouds.
#include "recon/cloud/surface_mesh.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <open3d/core/Tensor.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/t/geometry/RaycastingScene.h>

#include "capture/stats.h"
#include "fixtures/synthetic_world.h"

namespace viewsphere {
namespace {
using open3d::geometry::PointCloud;
using open3d::geometry::TriangleMesh;

std::vector<Eigen::Vector3d> RingCameras(double radius, int count) {
  std::vector<Eigen::Vector3d> centers;
  for (int i = 0; i < count; ++i) {
    const double az = 2.0 * M_PI * i / count;
    centers.emplace_back(radius * std::cos(az), radius * std::sin(az), 0.5 * radius * ((i % 2) ? 1.0 : -0.3));
  }
  return centers;
}

TEST(ReconstructSurface, SphereWithinTolerance) {
  std::mt19937 rng(1);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PointCloud cloud;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d dir = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    cloud.points_.push_back(dir * (1.0 + 0.002 * gauss(rng)));
  }
  // Normals first on their own: every one must point outward.
  PointCloud oriented = cloud;
  EstimateNormalsTowardCameras(&oriented, RingCameras(3.0, 12), Eigen::Vector3d::Zero(), 20);
  size_t outward = 0;
  for (size_t i = 0; i < oriented.points_.size(); ++i) outward += oriented.normals_[i].dot(oriented.points_[i]) > 0.0;
  EXPECT_EQ(outward, oriented.points_.size());

  MeshOptions options;
  options.poisson_depth = 7;
  options.threads = 1;
  MeshReport report;
  auto mesh = ReconstructSurface(cloud, nullptr, RingCameras(3.0, 12), options, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  EXPECT_TRUE(report.normals_estimated);
  EXPECT_GT(report.triangles, 5000u);
  std::vector<double> errors;
  for (const Eigen::Vector3d& v : mesh->vertices_) errors.push_back(std::abs(v.norm() - 1.0));
  const double median = Quantile(errors, 0.5), p99 = Quantile(errors, 0.99);
  std::fprintf(stderr, "sphere: %zu vertices, median |r - 1| %.5f, p99 %.5f\n", mesh->vertices_.size(), median, p99);
  EXPECT_LT(median, 0.0015);
  EXPECT_LT(p99, 0.008);
  // Coverage: the trimmed surface still reaches every direction.
  int empty_octants = 0;
  for (int octant = 0; octant < 8; ++octant) {
    bool any = false;
    for (const Eigen::Vector3d& v : mesh->vertices_) {
      any |= ((v.x() > 0) == bool(octant & 1)) && ((v.y() > 0) == bool(octant & 2)) && ((v.z() > 0) == bool(octant & 4));
    }
    empty_octants += !any;
  }
  EXPECT_EQ(empty_octants, 0);
  // Vertex normals point outward, as the oriented input.
  size_t outward_vertices = 0;
  for (size_t i = 0; i < mesh->vertices_.size(); ++i) outward_vertices += mesh->vertex_normals_[i].dot(mesh->vertices_[i]) > 0;
  EXPECT_GT(outward_vertices, 0.99 * mesh->vertices_.size());
}

TEST(ReconstructSurface, SyntheticObjectAgainstTheTrueSurface) {
  const SyntheticWorld world{SyntheticSceneOptions()};
  PointCloud cloud;
  for (const SurfaceSample& s : world.SampleSurface(40000, 5, true)) {
    cloud.points_.push_back(s.position);
    cloud.normals_.push_back(s.normal);
  }
  // The object's true surface as a ray-casting scene (exact point-to-mesh distances).
  const SceneMesh& scene_mesh = world.mesh();
  std::vector<float> vertices;
  for (const Eigen::Vector3f& v : scene_mesh.vertices) vertices.insert(vertices.end(), {v.x(), v.y(), v.z()});
  std::vector<uint32_t> triangles;
  for (size_t t = 0; t < scene_mesh.triangles.size(); ++t) {
    if (scene_mesh.triangle_labels[t] != SceneMesh::kObject) continue;
    const Eigen::Vector3i& tri = scene_mesh.triangles[t];
    triangles.insert(triangles.end(), {uint32_t(tri[0]), uint32_t(tri[1]), uint32_t(tri[2])});
  }
  namespace core = open3d::core;
  open3d::t::geometry::RaycastingScene truth(1);
  truth.AddTriangles(core::Tensor(vertices, {int64_t(vertices.size() / 3), 3}, core::Float32),
                     core::Tensor(triangles, {int64_t(triangles.size() / 3), 3}, core::UInt32));

  MeshOptions options;
  options.threads = 1;
  MeshReport report;
  auto mesh = ReconstructSurface(cloud, nullptr, {}, options, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  EXPECT_FALSE(report.normals_estimated);
  std::vector<float> query;
  for (const Eigen::Vector3d& v : mesh->vertices_) query.insert(query.end(), {float(v.x()), float(v.y()), float(v.z())});
  const std::vector<float> distance =
      truth.ComputeDistance(core::Tensor(query, {int64_t(query.size() / 3), 3}, core::Float32), 1).ToFlatVector<float>();
  std::vector<double> d(distance.begin(), distance.end());
  const double median = Quantile(d, 0.5), p95 = Quantile(d, 0.95);
  const double height = world.ObjectBounds().sizes().z();
  std::fprintf(stderr, "object (%.3f m): %zu vertices, distance to truth median %.5f m, p95 %.5f m, trimmed %zu\n",
               height, mesh->vertices_.size(), median, p95, report.trimmed_vertices);
  EXPECT_LT(median, 0.0002);  // 0.1 % of the 0.2 m object
  EXPECT_LT(p95, 0.001);
}

TEST(ReconstructSurface, RefusesEmptyAndTinyClouds) {
  PointCloud empty;
  auto none = ReconstructSurface(empty, nullptr, {}, MeshOptions(), nullptr);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kFailedPrecondition);
  PointCloud tiny;
  for (int i = 0; i < 30; ++i) tiny.points_.emplace_back(std::cos(i), std::sin(i), 0.1 * i);
  auto small = ReconstructSurface(tiny, nullptr, {}, MeshOptions(), nullptr);
  ASSERT_FALSE(small.ok());
  EXPECT_NE(small.status().message().find("30 points"), std::string::npos) << small.status().message();
  MeshOptions bad;
  bad.density_trim_quantile = 1.5;
  EXPECT_EQ(bad.Check().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
