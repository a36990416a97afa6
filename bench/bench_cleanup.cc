// Cleanup and surface on the synthetic world with ground-truth labels:
// share of table / background / outlier points removed and of object points
// kept, stage times; Poisson time and accuracy (distance of mesh vertices to
// the true object surface, coverage of the true surface) for ~200k points,
// with a sweep of the density-trim quantile; image colouring time.
// See docs/cleanup.md.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include <CLI/CLI.hpp>
#include <open3d/core/Tensor.h>
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/t/geometry/RaycastingScene.h>

#include "recon/cloud/cleanup.h"
#include "recon/cloud/test_util.h"
#include "recon/sfm/session_model.h"
#include "recon/cloud/surface_mesh.h"

namespace vs = viewsphere;
namespace core = open3d::core;
using Clock = std::chrono::steady_clock;

namespace {

double Seconds(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

core::Tensor Points(const std::vector<Eigen::Vector3d>& points) {
  std::vector<float> data;
  data.reserve(points.size() * 3);
  for (const Eigen::Vector3d& p : points) data.insert(data.end(), {float(p.x()), float(p.y()), float(p.z())});
  return core::Tensor(data, {int64_t(points.size()), 3}, core::Float32);
}

std::vector<float> Distances(const open3d::geometry::TriangleMesh& mesh, const std::vector<Eigen::Vector3d>& query) {
  std::vector<uint32_t> triangles;
  for (const Eigen::Vector3i& t : mesh.triangles_) triangles.insert(triangles.end(), {uint32_t(t[0]), uint32_t(t[1]), uint32_t(t[2])});
  open3d::t::geometry::RaycastingScene scene;
  scene.AddTriangles(Points(mesh.vertices_), core::Tensor(triangles, {int64_t(mesh.triangles_.size()), 3}, core::UInt32));
  std::vector<float> d = scene.ComputeDistance(Points(query)).ToFlatVector<float>();
  std::sort(d.begin(), d.end());
  return d;
}

// Distance of each query point to the nearest mesh vertex (an upper bound of
// the distance to the surface; Open3D 0.16's closest-point query aborts on an
// Eigen assertion for Poisson meshes here).
std::vector<float> VertexDistances(const open3d::geometry::TriangleMesh& mesh, const std::vector<Eigen::Vector3d>& query) {
  open3d::geometry::PointCloud vertices;
  vertices.points_ = mesh.vertices_;
  open3d::geometry::KDTreeFlann tree(vertices);
  std::vector<float> d;
  std::vector<int> index;
  std::vector<double> squared;
  for (const Eigen::Vector3d& q : query) {
    if (tree.SearchKNN(q, 1, index, squared) == 1) d.push_back(float(std::sqrt(squared[0])));
  }
  std::sort(d.begin(), d.end());
  return d;
}

float At(const std::vector<float>& sorted, double q) { return sorted[size_t(q * (sorted.size() - 1))]; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_cleanup: cleanup and Poisson surface on the synthetic world"};
  size_t object_samples = 200000, scene_samples = 300000;
  int depth = 8, threads = 2;
  double noise_mm = 0.5;
  app.add_option("--object-samples", object_samples, "Samples on the object")->capture_default_str();
  app.add_option("--scene-samples", scene_samples, "Samples on the whole scene")->capture_default_str();
  app.add_option("--noise-mm", noise_mm, "Gaussian noise per axis, mm")->capture_default_str();
  app.add_option("--depth", depth, "Poisson depth")->capture_default_str();
  app.add_option("--threads", threads, "Poisson / ray-cast threads")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // figures survive a crash in a later step

  const std::string dir = (std::filesystem::temp_directory_path() / ("vs_bench_cleanup_" + std::to_string(::getpid()))).string();
  vs::SyntheticSessionOptions session_options = vs::SmallSessionOptions(640, 480, 560.0, 12, 6, 500);
  session_options.render.msaa_samples = vs::RenderOptions().msaa_samples;  // as before: figures stay comparable
  auto made = vs::MakeDefaultSyntheticSession(dir, session_options);
  if (!made.ok()) return std::fprintf(stderr, "%s\n", made.status().ToString().c_str()), 1;
  const vs::SyntheticWorld& world = *made->world;
  const vs::SyntheticSessionTruth* truth = &made->truth;
  auto session = vs::LoadSessionModel(dir, 2);
  if (!session.ok() || !session->volume) return std::fprintf(stderr, "cannot load the session\n"), 1;
  const double scale = truth->model_from_world.scale;

  vs::testing_util::LabelledCloudOptions cloud_options;
  cloud_options.object_samples = object_samples;
  cloud_options.scene_samples = scene_samples;
  cloud_options.noise_m = noise_mm / 1000.0;
  const auto input = vs::testing_util::MakeLabelledCloud(world, truth->model_from_world, cloud_options);
  std::printf("cloud: %zu points (object %zu samples, scene %zu samples, noise %.2f mm, %.0f %% outliers)\n",
              input.cloud.points_.size(), object_samples, scene_samples, noise_mm, 100 * cloud_options.outlier_fraction);

  auto start = Clock::now();
  auto cleaned = vs::AutomaticCleanup(input.cloud, &*session->volume, vs::CleanupOptions());
  const double clean_seconds = Seconds(start);
  if (!cleaned.ok()) return std::fprintf(stderr, "%s\n", cleaned.status().ToString().c_str()), 1;
  for (const vs::CleanupStage& stage : cleaned->stages)
    std::printf("  stage %-10s removed %7zu in %.2f s\n", stage.name.c_str(), stage.removed.size(), stage.seconds);
  const auto kept = vs::testing_util::KeptShareByLabel(input.labels, cleaned->kept);
  std::printf("cleanup: %.2f s; object kept %.2f %%, removed: table %.2f %%, background %.2f %%, outliers %.2f %%\n",
              clean_seconds, 100 * kept[0], 100 * (1 - kept[1]), 100 * (1 - kept[2]), 100 * (1 - kept[3]));

  const auto cloud = input.cloud.SelectByIndex(cleaned->kept);
  cloud->normals_.clear();  // as from a dense step without normals: estimate and orient them
  std::vector<Eigen::Vector3d> centers;
  std::vector<vs::ColorView> views;
  for (const auto& [id, image] : session->model.images) {
    centers.push_back(vs::CameraCenter(image.cam_from_world));
    views.push_back({image.cam_from_world, session->model.cameras.at(image.camera_id).intrinsics, session->image_paths.at(id)});
  }
  // Ground truth: dense samples of the true object surface (coverage) and its triangles (accuracy).
  std::vector<Eigen::Vector3d> true_samples;
  for (const auto& s : world.SampleSurface(50000, 99, true)) true_samples.push_back(truth->model_from_world.Apply(s.position));
  open3d::geometry::TriangleMesh true_object;
  const vs::SceneMesh& scene = world.mesh();
  for (const Eigen::Vector3f& v : scene.vertices) true_object.vertices_.push_back(truth->model_from_world.Apply(v.cast<double>()));
  for (size_t t = 0; t < scene.triangles.size(); ++t)
    if (scene.triangle_labels[t] == vs::SceneMesh::kObject) true_object.triangles_.push_back(scene.triangles[t]);

  const double mm = 1000.0 / scale;
  for (double trim : {0.0, 0.01, 0.02, 0.05, 0.1}) {
    vs::MeshOptions options;
    options.poisson_depth = depth;
    options.threads = threads;
    options.density_trim_quantile = trim;
    vs::MeshReport report;
    start = Clock::now();
    auto mesh = vs::ReconstructSurface(*cloud, &*session->volume, centers, options, &report);
    const double seconds = Seconds(start);
    if (!mesh.ok()) return std::fprintf(stderr, "%s\n", mesh.status().ToString().c_str()), 1;
    const auto accuracy = Distances(true_object, mesh->vertices_);
    const auto completeness = VertexDistances(*mesh, true_samples);
    const double covered = double(std::lower_bound(completeness.begin(), completeness.end(), float(1.0 / mm)) -
                                  completeness.begin()) / completeness.size();
    std::printf("mesh depth %d trim %.2f: %.2f s total (poisson %.2f s, normals %s), %zu vertices %zu triangles; "
                "vertex->truth median %.3f mm p95 %.3f mm p99 %.3f mm max %.2f mm; true surface within 1 mm of a mesh vertex %.2f %%\n",
                depth, trim, seconds, report.poisson_seconds, report.normals_estimated ? "estimated" : "given",
                report.vertices, report.triangles, mm * At(accuracy, 0.5), mm * At(accuracy, 0.95),
                mm * At(accuracy, 0.99), mm * accuracy.back(), 100 * covered);
    if (trim == vs::MeshOptions().density_trim_quantile) {
      start = Clock::now();
      auto status = vs::ColorMeshFromViews(&*mesh, views, options, &report);
      if (!status.ok()) return std::fprintf(stderr, "%s\n", status.ToString().c_str()), 1;
      std::printf("  colour from %zu views: %.2f s, %zu vertices from images, %zu from the cloud\n", views.size(),
                  Seconds(start), report.colored_from_images, report.colored_from_cloud);
    }
  }
  std::filesystem::remove_all(dir);
  return 0;
}
