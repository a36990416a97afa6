#include "recon/cloud/surface_mesh.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <queue>

#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>

#include "recon/cloud/ply.h"
#include "recon/cloud/raycaster.h"
#include "recon/sfm/session_model.h"
#include "recon/sfm/camera.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using open3d::geometry::PointCloud;
using open3d::geometry::TriangleMesh;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// Bilinear sample of a BGR image at OpenCV pixel coordinates; RGB in [0, 1].
Eigen::Vector3d SampleBilinear(const cv::Mat& image, double x, double y) {
  x = std::clamp(x, 0.0, image.cols - 1.0);
  y = std::clamp(y, 0.0, image.rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), image.cols - 2 < 0 ? 0 : image.cols - 2);
  const int y0 = std::min(static_cast<int>(y), image.rows - 2 < 0 ? 0 : image.rows - 2);
  const int x1 = std::min(x0 + 1, image.cols - 1);
  const int y1 = std::min(y0 + 1, image.rows - 1);
  const double fx = x - x0;
  const double fy = y - y0;
  Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
  const auto add = [&](int px, int py, double w) {
    const cv::Vec3b& c = image.at<cv::Vec3b>(py, px);
    rgb += w * Eigen::Vector3d(c[2], c[1], c[0]);
  };
  add(x0, y0, (1 - fx) * (1 - fy));
  add(x1, y0, fx * (1 - fy));
  add(x0, y1, (1 - fx) * fy);
  add(x1, y1, fx * fy);
  return rgb / 255.0;
}

}  // namespace

Status MeshOptions::Check() const {
  if (poisson_depth < 4 || poisson_depth > 12)
    return Status(StatusCode::kInvalidArgument, "mesh: poisson_depth must be in [4, 12]");
  if (!(poisson_scale >= 1.0 && poisson_scale <= 2.0))
    return Status(StatusCode::kInvalidArgument, "mesh: poisson_scale must be in [1, 2]");
  if (threads < 0) return Status(StatusCode::kInvalidArgument, "mesh: threads must be >= 0");
  if (normal_neighbors < 3) return Status(StatusCode::kInvalidArgument, "mesh: normal_neighbors must be >= 3");
  if (!(density_trim_quantile >= 0.0 && density_trim_quantile < 1.0))
    return Status(StatusCode::kInvalidArgument, "mesh: density_trim_quantile must be in [0, 1)");
  if (!(crop_margin >= 0.0)) return Status(StatusCode::kInvalidArgument, "mesh: crop_margin must be >= 0");
  if (color_views < 1) return Status(StatusCode::kInvalidArgument, "mesh: color_views must be >= 1");
  if (!(min_view_cos >= 0.0 && min_view_cos < 1.0))
    return Status(StatusCode::kInvalidArgument, "mesh: min_view_cos must be in [0, 1)");
  if (min_points < 10) return Status(StatusCode::kInvalidArgument, "mesh: min_points must be >= 10");
  return Status::Ok();
}

void EstimateNormalsTowardCameras(PointCloud* cloud, const std::vector<Eigen::Vector3d>& camera_centers,
                                  const Eigen::Vector3d& fallback_center, int neighbors) {
  cloud->EstimateNormals(open3d::geometry::KDTreeSearchParamKNN(neighbors));
  const size_t n = cloud->points_.size();
  if (n < 2) return;
  // Per-point votes are unreliable where a surface is seen only at grazing
  // angles (a camera's ray may pass through the object), so orient
  // consistently by propagation over the neighbour graph, most parallel
  // neighbours first (Prim on 1 - |n_i . n_j|, after Hoppe et al.), and give
  // each connected part the sign most of its points vote for: toward the
  // nearest camera, or away from `fallback_center` without cameras.
  // (Open3D's OrientNormalsConsistentTangentPlane propagates too, but over
  // one tree and without the per-part sign.)
  const int k = std::min<int>(10, static_cast<int>(n) - 1);
  open3d::geometry::KDTreeFlann tree(*cloud);
  std::vector<int> graph(n * k, -1);
  {
    std::vector<int> index;
    std::vector<double> squared;
    for (size_t i = 0; i < n; ++i) {
      const int found = tree.SearchKNN(cloud->points_[i], k + 1, index, squared);
      int slot = 0;
      for (int m = 0; m < found && slot < k; ++m) {
        if (static_cast<size_t>(index[m]) != i) graph[i * k + slot++] = index[m];
      }
    }
  }
  const auto vote = [&](size_t i) {
    const Eigen::Vector3d& p = cloud->points_[i];
    Eigen::Vector3d toward = p - fallback_center;
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& c : camera_centers) {
      const double distance = (c - p).squaredNorm();
      if (distance < nearest) nearest = distance, toward = c - p;
    }
    return cloud->normals_[i].dot(toward) >= 0.0 ? 1 : -1;
  };
  std::vector<char> done(n, 0);
  using Edge = std::pair<double, std::pair<int, int>>;  // cost, (from, to)
  for (size_t seed = 0; seed < n; ++seed) {
    if (done[seed]) continue;
    std::vector<size_t> part;
    std::priority_queue<Edge, std::vector<Edge>, std::greater<>> queue;
    const auto visit = [&](size_t i) {
      done[i] = 1;
      part.push_back(i);
      for (int m = 0; m < k; ++m) {
        const int j = graph[i * k + m];
        if (j >= 0 && !done[j]) {
          queue.push({1.0 - std::abs(cloud->normals_[i].dot(cloud->normals_[j])), {static_cast<int>(i), j}});
        }
      }
    };
    visit(seed);
    while (!queue.empty()) {
      const auto [from, to] = queue.top().second;
      queue.pop();
      if (done[to]) continue;
      if (cloud->normals_[from].dot(cloud->normals_[to]) < 0.0) cloud->normals_[to] = -cloud->normals_[to];
      visit(static_cast<size_t>(to));
    }
    int64_t agree = 0;
    for (size_t i : part) agree += vote(i);
    if (agree < 0) {
      for (size_t i : part) cloud->normals_[i] = -cloud->normals_[i];
    }
  }
}

StatusOr<TriangleMesh> ReconstructSurface(const PointCloud& input, const ObjectVolume* volume,
                                          const std::vector<Eigen::Vector3d>& camera_centers,
                                          const MeshOptions& options, MeshReport* report) {
  VS_RETURN_IF_ERROR(options.Check());
  MeshReport local;
  MeshReport& out = report ? *report : local;
  out.input_points = input.points_.size();
  // Poisson on an empty cloud crashes (as colmap's poisson_mesher does): refuse early.
  if (input.points_.size() < static_cast<size_t>(options.min_points)) {
    return Status(StatusCode::kFailedPrecondition,
                  "the cloud has " + std::to_string(input.points_.size()) + " points, fewer than the " +
                      std::to_string(options.min_points) + " a surface needs; rerun `viewsphere dense`/`clean`");
  }
  PointCloud cloud = input;
  if (!cloud.HasNormals()) {
    const Eigen::Vector3d center = volume ? volume->center : cloud.GetCenter();
    EstimateNormalsTowardCameras(&cloud, camera_centers, center, options.normal_neighbors);
    out.normals_estimated = true;
  } else {
    cloud.NormalizeNormals();
  }

  const auto start = Clock::now();
  auto [poisson, densities] = TriangleMesh::CreateFromPointCloudPoisson(
      cloud, static_cast<size_t>(options.poisson_depth), 0.0f, static_cast<float>(options.poisson_scale), false,
      options.threads == 0 ? -1 : options.threads);
  out.poisson_seconds = SecondsSince(start);
  if (!poisson || poisson->vertices_.empty() || densities.size() != poisson->vertices_.size()) {
    return Status(StatusCode::kFailedPrecondition, "Poisson reconstruction gave no surface for " +
                                                       std::to_string(cloud.points_.size()) + " points");
  }
  TriangleMesh& mesh = *poisson;
  out.poisson_vertices = mesh.vertices_.size();

  if (options.density_trim_quantile > 0.0) {
    std::vector<double> sorted = densities;
    const size_t k = static_cast<size_t>(options.density_trim_quantile * static_cast<double>(sorted.size()));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
    const double threshold = sorted[k];
    std::vector<bool> remove(densities.size());
    for (size_t i = 0; i < densities.size(); ++i) remove[i] = densities[i] < threshold;
    out.trimmed_vertices = static_cast<size_t>(std::count(remove.begin(), remove.end(), true));
    mesh.RemoveVerticesByMask(remove);
  }
  if (options.crop_to_volume && volume != nullptr) {
    std::vector<bool> remove(mesh.vertices_.size());
    for (size_t i = 0; i < mesh.vertices_.size(); ++i) remove[i] = !volume->Contains(mesh.vertices_[i], options.crop_margin);
    out.cropped_vertices = static_cast<size_t>(std::count(remove.begin(), remove.end(), true));
    mesh.RemoveVerticesByMask(remove);
  }
  mesh.RemoveDegenerateTriangles();
  mesh.RemoveUnreferencedVertices();
  if (mesh.triangles_.empty()) {
    return Status(StatusCode::kFailedPrecondition,
                  "the surface is empty after trimming and cropping; check SESSION/model/object.json or lower "
                  "--trim-quantile");
  }
  mesh.ComputeVertexNormals();

  // Default colours: the nearest cloud point's (the dense step's colour).
  mesh.vertex_colors_.assign(mesh.vertices_.size(), Eigen::Vector3d::Constant(0.5));
  if (cloud.HasColors()) {
    open3d::geometry::KDTreeFlann tree(cloud);
    std::vector<int> index;
    std::vector<double> squared;
    for (size_t i = 0; i < mesh.vertices_.size(); ++i) {
      if (tree.SearchKNN(mesh.vertices_[i], 1, index, squared) == 1) mesh.vertex_colors_[i] = cloud.colors_[index[0]];
    }
  }
  out.colored_from_cloud = mesh.vertices_.size();
  out.vertices = mesh.vertices_.size();
  out.triangles = mesh.triangles_.size();
  return std::move(mesh);
}

Status ColorMeshFromViews(TriangleMesh* mesh, const std::vector<ColorView>& views, const MeshOptions& options,
                          MeshReport* report, const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  const auto start = Clock::now();
  const size_t n = mesh->vertices_.size();
  if (n == 0 || views.empty()) return Status::Ok();
  if (!mesh->HasVertexNormals()) mesh->ComputeVertexNormals();
  std::vector<std::optional<SfmCameraModel>> models;
  for (const ColorView& view : views) {
    VS_RETURN_IF_ERROR(CheckSfmCamera(view.intrinsics));
    models.push_back(SfmCameraModelFromName(view.intrinsics.model));
  }
  std::vector<Eigen::Vector3d> centers;
  for (const ColorView& view : views) centers.push_back(CameraCenter(view.cam_from_world));

  // Candidates per vertex: the views it faces most, projecting inside the image.
  const int max_candidates = std::min<int>(static_cast<int>(views.size()), 2 * options.color_views + 2);
  struct Candidate {
    uint32_t vertex;
    uint32_t view;
    float weight;
    float u, v;  // COLMAP pixel
  };
  std::vector<Candidate> candidates;
  candidates.reserve(n * static_cast<size_t>(max_candidates));
  std::vector<std::pair<double, int>> scored;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& x = mesh->vertices_[i];
    const Eigen::Vector3d& normal = mesh->vertex_normals_[i];
    scored.clear();
    for (size_t v = 0; v < views.size(); ++v) {
      const double cos = normal.dot((centers[v] - x).normalized());
      if (cos >= options.min_view_cos) scored.emplace_back(cos, static_cast<int>(v));
    }
    std::sort(scored.begin(), scored.end(), std::greater<>());
    int taken = 0;
    for (const auto& [cos, v] : scored) {
      if (taken == max_candidates) break;
      const Eigen::Vector3d x_cam = views[v].cam_from_world * x;
      if (x_cam.z() <= 0.0) continue;
      const Eigen::Vector2d pixel = SfmProject(*models[v], views[v].intrinsics.params, x_cam.head<2>() / x_cam.z());
      if (pixel.x() < 0.0 || pixel.y() < 0.0 || pixel.x() >= views[v].intrinsics.width ||
          pixel.y() >= views[v].intrinsics.height)
        continue;
      candidates.push_back({static_cast<uint32_t>(i), static_cast<uint32_t>(v), static_cast<float>(cos * cos),
                            static_cast<float>(pixel.x()), static_cast<float>(pixel.y())});
      ++taken;
    }
  }

  // Occlusion: a ray from just off the surface to the camera must not hit the mesh.
  std::vector<char> visible(candidates.size(), 0);
  if (!candidates.empty()) {
    const Eigen::Vector3d extent = mesh->GetMaxBound() - mesh->GetMinBound();
    const double offset = 1e-3 * extent.norm();
    StatusOr<std::unique_ptr<MeshRaycaster>> raycaster = MeshRaycaster::Create(mesh->vertices_, mesh->triangles_);
    VS_RETURN_IF_ERROR(raycaster.status());
    for (size_t k = 0; k < candidates.size(); ++k) {
      const Candidate& c = candidates[k];
      const Eigen::Vector3d origin = mesh->vertices_[c.vertex] + offset * mesh->vertex_normals_[c.vertex];
      visible[k] = (*raycaster)->Occluded(origin, centers[c.view] - origin) ? 0 : 1;  // t = 1 at the camera
    }
  }

  // The best `color_views` visible candidates of each vertex (candidates are in descending cos per vertex).
  std::vector<int> used(n, 0);
  std::vector<std::vector<size_t>> by_view(views.size());
  for (size_t k = 0; k < candidates.size(); ++k) {
    if (!visible[k] || used[candidates[k].vertex] >= options.color_views) continue;
    ++used[candidates[k].vertex];
    by_view[candidates[k].view].push_back(k);
  }
  std::vector<Eigen::Vector3d> sum(n, Eigen::Vector3d::Zero());
  std::vector<double> weight(n, 0.0);
  for (size_t v = 0; v < views.size(); ++v) {
    if (by_view[v].empty()) continue;
    const cv::Mat image = cv::imread(views[v].image_path, cv::IMREAD_COLOR);
    if (image.empty()) {
      return Status(StatusCode::kNotFound, "cannot read image " + views[v].image_path + " to colour the mesh");
    }
    // Camera parameters refer to intrinsics.width x height; the file may be scaled.
    const double sx = static_cast<double>(image.cols) / views[v].intrinsics.width;
    const double sy = static_cast<double>(image.rows) / views[v].intrinsics.height;
    for (size_t k : by_view[v]) {
      const Candidate& c = candidates[k];
      // COLMAP pixel -> OpenCV pixel centre convention.
      sum[c.vertex] += c.weight * SampleBilinear(image, c.u * sx - 0.5, c.v * sy - 0.5);
      weight[c.vertex] += c.weight;
    }
    if (progress) progress("colour: view " + std::to_string(v + 1) + "/" + std::to_string(views.size()) + " sampled " +
                           std::to_string(by_view[v].size()) + " vertices");
  }
  size_t colored = 0;
  for (size_t i = 0; i < n; ++i) {
    if (weight[i] > 0.0) {
      mesh->vertex_colors_[i] = sum[i] / weight[i];
      ++colored;
    }
  }
  if (report) {
    report->colored_from_images = colored;
    report->colored_from_cloud = n - colored;
    report->color_seconds = SecondsSince(start);
  }
  return Status::Ok();
}

StatusOr<MeshSessionReport> MeshSession(const std::string& session_dir, const MeshOptions& options,
                                        const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  MeshSessionReport report;
  const fs::path session(session_dir);
  std::error_code ec;
  if (!fs::is_directory(session, ec)) return Status(StatusCode::kNotFound, "session " + session_dir + " does not exist");
  // The most complete cloud first: filled.ply is the cleaned (else fused)
  // cloud with the hull's plausible points where stereo left holes (`hull --fill`).
  const fs::path filled = session / "dense" / "filled.ply";
  const fs::path cleaned = session / "dense" / "cleaned.ply";
  const fs::path fused = session / "dense" / "fused.ply";
  const fs::path hull = session / "hull" / "hull.ply";
  report.output_path = (session / "mesh" / "mesh.ply").string();
  for (const fs::path& candidate : {filled, cleaned, fused}) {
    if (fs::exists(candidate, ec)) {
      report.input_path = candidate.string();
      break;
    }
  }
  if (report.input_path.empty() && fs::exists(hull, ec)) {
    // No dense cloud at all (an object stereo cannot see): the surface is the
    // hull's own watertight mesh, already coloured from the shots.
    StatusOr<TriangleMesh> hull_mesh = ReadMeshPly(hull.string());
    if (!hull_mesh.ok()) return hull_mesh.status();
    if (hull_mesh->triangles_.empty())
      return Status(StatusCode::kFailedPrecondition, hull.string() + " holds no triangles; rerun `viewsphere hull " + session_dir + "`");
    report.input_path = hull.string();
    report.from_hull = true;
    report.mesh.triangles = hull_mesh->triangles_.size();
    if (progress) progress("no dense cloud: the mesh is the hull's surface (" + hull.string() + ")");
    VS_RETURN_IF_ERROR(WriteMeshPly(report.output_path, *hull_mesh));
    return report;
  }
  if (report.input_path.empty()) {
    return Status(StatusCode::kNotFound, "none of " + filled.string() + ", " + cleaned.string() + ", " + fused.string() +
                                             " or " + hull.string() + " exists; run `viewsphere dense " + session_dir +
                                             "` (and `clean`), or `segment` and `hull` for an object without texture");
  }
  StatusOr<PointCloud> cloud = ReadCloudPly(report.input_path);
  if (!cloud.ok()) return cloud.status();
  if (cloud->points_.empty()) {
    return Status(StatusCode::kFailedPrecondition, report.input_path + " holds no points; rerun `viewsphere dense`/`clean`");
  }
  if (progress) progress("read " + std::to_string(cloud->points_.size()) + " points from " + report.input_path);

  // The model gives cameras (normal orientation, colours) and the volume; both optional.
  std::optional<SessionModel> session_model;
  std::optional<ObjectVolume> volume;
  if (fs::exists(session / "model", ec)) {
    // Cameras are checked below (CheckSfmCamera) when colours are taken from them.
    StatusOr<SessionModel> loaded = LoadSessionModel(session_dir, SessionModelNeeds{1, false, "mesh"});
    if (loaded.ok()) {
      session_model = std::move(*loaded);
      volume = session_model->volume;
    } else if (loaded.status().code() == StatusCode::kCorrupt) {
      return loaded.status();
    } else if (progress) {
      progress("no usable model (" + loaded.status().message() + "): colours from the cloud only");
    }
  }
  std::vector<Eigen::Vector3d> camera_centers;
  std::vector<ColorView> views;
  if (session_model) {
    for (const auto& [image_id, image] : session_model->model.images) {
      camera_centers.push_back(CameraCenter(image.cam_from_world));
      const auto camera = session_model->model.cameras.find(image.camera_id);
      const auto path = session_model->image_paths.find(image_id);
      if (camera == session_model->model.cameras.end() || path == session_model->image_paths.end()) continue;
      views.push_back({image.cam_from_world, camera->second.intrinsics, path->second});
    }
  }

  StatusOr<TriangleMesh> mesh = ReconstructSurface(*cloud, volume ? &*volume : nullptr, camera_centers, options, &report.mesh);
  if (!mesh.ok()) {
    return Status(mesh.status().code(), mesh.status().message() + "; " + report.output_path + " was not changed");
  }
  if (progress) {
    progress("poisson depth " + std::to_string(options.poisson_depth) + ": " + std::to_string(report.mesh.poisson_vertices) +
             " vertices, trimmed " + std::to_string(report.mesh.trimmed_vertices) + ", cropped " +
             std::to_string(report.mesh.cropped_vertices) + ", " + std::to_string(report.mesh.triangles) + " triangles");
  }
  if (options.color_from_images && !views.empty()) {
    VS_RETURN_IF_ERROR(ColorMeshFromViews(&*mesh, views, options, &report.mesh, progress));
  }
  VS_RETURN_IF_ERROR(WriteMeshPly(report.output_path, *mesh));
  return report;
}

}  // namespace viewsphere
