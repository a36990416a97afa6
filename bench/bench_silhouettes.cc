// Issue 14's benchmarks 2 and 5 on the synthetic plain object (one flat
// colour: stereo has nothing to match on it), with the renderer's true masks:
//  - benchmark 2: the dense cloud alone (masks used), the visual hull, the
//    photo hull and the filled cloud (dense + plausible points) against the
//    true object surface: accuracy / completeness / F-score at tau = 0.5, 1
//    and 2 % of the object's size, the hulls' volume IoU against the true
//    solid on a common voxel grid, the time of each step. Goal: hull and
//    photo hull F >= 0.9 at 1 % where the dense cloud alone is far below;
//  - benchmark 5: `viewsphere hull` time for 50 shots at ~1 MP at depth 8
//    (carve + mesh; goal <= 30 s on 2 cores) and the photo hull's at depth 7.
//
// Hull points are samples uniform on the hull's mesh (Open3D
// SamplePointsUniformly). `hull` cuts the hulls at the table (the session's
// support, z = 0), so they end in a flat base; the truth has no base (no view
// sees it), so rows "without its base" leave out the base's samples. Row (b')
// is the hull carved under the table too: the cone under the base that no
// view from above can carve. Inside test of the true solid: the signed crossings of a
// ray along +x with the object's triangles (SyntheticWorld::Raycast, outward
// normals; entering when the normal faces the ray) give the winding number,
// inside when > 0, which is right for the object's overlapping closed parts
// (handle ends buried in the body). Checked on known points before use.
//   build/bench/bench_silhouettes [--views 24 --width 640 --height 480 --depth 7] [--dir D]
//                                 [--b5-views 50 --b5-width 1152 --b5-height 864 --b5-depth 8 --b5-photo-depth 7]
//                                 [--photo-threshold 18] [--no-b2] [--no-b5]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/utility/Random.h>

#include "bench/bench_stats.h"
#include "fixtures/synthetic_session.h"
#include "recon/cloud/ply.h"
#include "recon/dense/fusion.h"
#include "recon/dense/reconstruction.h"
#include "recon/hull/session.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

constexpr double kTauFractions[] = {0.005, 0.01, 0.02};
constexpr double kGoalF = 0.9;

// Progress on stderr without the per-view lines.
void Progress(const std::string& line) {
  if (line.find("view") == std::string::npos) std::fprintf(stderr, "%s\n", line.c_str());
}

// A synthetic plain-object session with the renderer's masks in `dir`
// (reused when its truth.json is there: the folder name holds the sizes).
StatusOr<SyntheticSessionTruth> PlainSession(const std::string& dir, const SyntheticWorld& world, int views, int width,
                                             int height) {
  std::error_code ec;
  if (fs::exists(fs::path(dir) / "truth.json", ec) && fs::exists(fs::path(dir) / "masks", ec))
    return ReadSyntheticSessionTruth(dir);
  StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
  if (!renderer.ok()) return renderer.status();
  SyntheticSessionOptions options;
  options.width = width;
  options.height = height;
  options.focal_px = 900.0 * width / 1024.0;
  options.ring_views = views * 3 / 5;
  options.upper_views = views - options.ring_views;
  options.write_masks = true;
  fs::remove_all(dir, ec);
  return MakeSyntheticSession(dir, world, renderer->get(), options);
}

// Signed crossings of the ray from `origin` along +x over `length` metres
// with the object's triangles: (x of the crossing, +1 entering / -1 leaving).
// Other labels (table, background) are passed through. nullopt when the
// crossings do not add up to 0 (the ray must end outside the object: it
// slipped through an edge), so the caller retries a nudged ray.
std::optional<std::vector<std::pair<double, int>>> ObjectCrossings(const SyntheticWorld& world,
                                                                   const Eigen::Vector3d& origin, double length) {
  constexpr double kStep = 1e-6;  // past the hit: above the float BVH's error at these distances
  std::vector<std::pair<double, int>> crossings;
  Eigen::Vector3d at = origin;
  int winding = 0;
  while (at.x() < origin.x() + length) {
    const std::optional<RayHit> hit = world.Raycast(at, Eigen::Vector3d::UnitX(), origin.x() + length - at.x());
    if (!hit) break;
    if (hit->label == SceneMesh::kObject && hit->normal.x() != 0.0) {
      const int delta = hit->normal.x() < 0.0 ? 1 : -1;
      crossings.emplace_back(hit->position.x(), delta);
      winding += delta;
    }
    at = hit->position + kStep * Eigen::Vector3d::UnitX();
  }
  if (winding != 0) return std::nullopt;
  return crossings;
}

// Whether the world point is inside the true object: the winding number at
// the point along a ray along +x across the object's bounds (it starts and
// ends outside). nullopt when the ray and its nudged retries slip through edges.
std::optional<bool> InsideTrueObject(const SyntheticWorld& world, const Eigen::Vector3d& point) {
  const Eigen::AlignedBox3d bounds = world.ObjectBounds();
  const double start_x = std::min(bounds.min().x(), point.x()) - 0.01;
  const double length = std::max(bounds.max().x(), point.x()) + 0.01 - start_x;
  for (int attempt = 0; attempt < 4; ++attempt) {
    const Eigen::Vector3d origin(start_x, point.y() + 1.3e-7 * attempt, point.z() + 0.7e-7 * attempt);
    const auto crossings = ObjectCrossings(world, origin, length);
    if (!crossings) continue;
    int winding = 0;
    for (const auto& [x, delta] : *crossings)
      if (x < point.x()) winding += delta;
    return winding > 0;
  }
  return std::nullopt;
}

// Known answers for the inside test: the body's axis at mid height is
// inside, points above the lid, under the base and beside the bounds are
// outside, surface samples moved 0.5 mm along their outward normal are
// outside and 0.5 mm against it inside. Prints the counts; false when a
// known point is wrong or fewer than 99 % of the samples agree.
bool CheckInsideTest(const SyntheticWorld& world) {
  const Eigen::AlignedBox3d bounds = world.ObjectBounds();
  const double height = bounds.max().z() - bounds.min().z();
  const std::vector<std::pair<Eigen::Vector3d, bool>> known = {
      {Eigen::Vector3d(0.0, 0.0, 0.5 * height), true},
      {Eigen::Vector3d(0.0, 0.0, 0.25 * height), true},
      {Eigen::Vector3d(0.0, 0.0, height + 0.002), false},
      {Eigen::Vector3d(0.0, 0.0, -0.002), false},
      {Eigen::Vector3d(bounds.min().x() - 0.002, 0.0, 0.5 * height), false},
      {Eigen::Vector3d(0.0, bounds.max().y() + 0.002, 0.5 * height), false},
  };
  bool ok = true;
  for (const auto& [point, inside] : known) {
    const std::optional<bool> got = InsideTrueObject(world, point);
    if (!got || *got != inside) {
      std::printf("inside test WRONG at (%.4f, %.4f, %.4f): expected %s\n", point.x(), point.y(), point.z(),
                  inside ? "inside" : "outside");
      ok = false;
    }
  }
  int agree = 0, total = 0, undecided = 0;
  for (const SurfaceSample& s : world.SampleSurface(1000, 5, true)) {
    for (const double offset : {-0.0005, 0.0005}) {
      const std::optional<bool> got = InsideTrueObject(world, s.position + offset * s.normal);
      ++total;
      if (!got) ++undecided;
      else if (*got == (offset < 0.0)) ++agree;
    }
  }
  std::printf("inside test: %zu known points %s; %d of %d surface samples +-0.5 mm along the normal right (%d undecided)\n",
              known.size(), ok ? "right" : "NOT all right", agree, total, undecided);
  return ok && agree >= 0.99 * total;
}

// Occupancy on a world-axis grid of cubes of side `voxel` from `origin`.
struct VoxelGrid {
  Eigen::Vector3d origin;
  double voxel = 0.0;
  Eigen::Vector3i dims;
  size_t Index(int i, int j, int k) const { return (static_cast<size_t>(k) * dims.y() + j) * dims.x() + i; }
  size_t size() const { return static_cast<size_t>(dims.x()) * dims.y() * dims.z(); }
  Eigen::Vector3d Center(int i, int j, int k) const { return origin + voxel * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5); }
};

// The true solid on the grid, one +x ray per row of voxels. `bad_rows`: rows
// no nudged ray crossed consistently (left empty).
std::vector<uint8_t> TrueOccupancy(const SyntheticWorld& world, const VoxelGrid& grid, int* bad_rows) {
  std::vector<uint8_t> inside(grid.size(), 0);
  *bad_rows = 0;
  const double length = grid.voxel * (grid.dims.x() + 2);
  for (int k = 0; k < grid.dims.z(); ++k) {
    for (int j = 0; j < grid.dims.y(); ++j) {
      std::optional<std::vector<std::pair<double, int>>> crossings;
      for (int attempt = 0; attempt < 4 && !crossings; ++attempt) {
        // Off the voxel centres by an odd fraction, so rows never run along the mesh's edges.
        const Eigen::Vector3d origin =
            grid.Center(0, j, k) + Eigen::Vector3d(-1.5 * grid.voxel, 1.3e-7 * (attempt + 1), 0.7e-7 * (attempt + 1));
        crossings = ObjectCrossings(world, origin, length);
      }
      if (!crossings) {
        ++*bad_rows;
        continue;
      }
      std::sort(crossings->begin(), crossings->end());
      size_t next = 0;
      int winding = 0;
      for (int i = 0; i < grid.dims.x(); ++i) {
        const double x = grid.Center(i, j, k).x();
        while (next < crossings->size() && (*crossings)[next].first < x) winding += (*crossings)[next++].second;
        inside[grid.Index(i, j, k)] = winding > 0 ? 1 : 0;
      }
    }
  }
  return inside;
}

// A closed hull mesh's occupancy on the grid: 2 inside, 1 on the surface (a
// voxel holding one of the mesh's uniform samples, 16 per voxel face's area:
// spacing a quarter voxel, so the shell has no gap a 6-neighbour walk slips
// through), 0 outside (reached from the grid's border through 6-neighbours
// without crossing the surface). Open3D's RaycastingScene (ComputeOccupancy,
// CastRays) would be the direct test, but in this install (Open3D 0.16.1
// Debian, Embree 3.13.5) every ray misses, even on Open3D's own sphere; its
// VoxelGrid::CreateFromTriangleMeshWithinBounds took 9 minutes here.
std::vector<uint8_t> MeshOccupancy(open3d::geometry::TriangleMesh mesh_world, const VoxelGrid& grid) {
  std::vector<uint8_t> label(grid.size(), 2);
  open3d::utility::random::Seed(13);
  const size_t count = static_cast<size_t>(16.0 * mesh_world.GetSurfaceArea() / (grid.voxel * grid.voxel)) + 1;
  const std::shared_ptr<open3d::geometry::PointCloud> samples = mesh_world.SamplePointsUniformly(count);
  for (const Eigen::Vector3d& p : samples->points_) {
    const Eigen::Vector3i g = ((p - grid.origin) / grid.voxel).array().floor().cast<int>();
    if ((g.array() >= 0).all() && (g.array() < grid.dims.array()).all()) label[grid.Index(g.x(), g.y(), g.z())] = 1;
  }
  std::vector<Eigen::Vector3i> stack;
  const auto visit = [&](int i, int j, int k) {
    if (i < 0 || j < 0 || k < 0 || i >= grid.dims.x() || j >= grid.dims.y() || k >= grid.dims.z()) return;
    uint8_t& l = label[grid.Index(i, j, k)];
    if (l != 2) return;
    l = 0;
    stack.emplace_back(i, j, k);
  };
  for (int k = 0; k < grid.dims.z(); ++k)
    for (int j = 0; j < grid.dims.y(); ++j)
      for (int i = 0; i < grid.dims.x(); ++i)
        if (i == 0 || j == 0 || k == 0 || i == grid.dims.x() - 1 || j == grid.dims.y() - 1 || k == grid.dims.z() - 1)
          visit(i, j, k);
  while (!stack.empty()) {
    const Eigen::Vector3i c = stack.back();
    stack.pop_back();
    visit(c.x() - 1, c.y(), c.z());
    visit(c.x() + 1, c.y(), c.z());
    visit(c.x(), c.y() - 1, c.z());
    visit(c.x(), c.y() + 1, c.z());
    visit(c.x(), c.y(), c.z() - 1);
    visit(c.x(), c.y(), c.z() + 1);
  }
  return label;
}

struct VolumeFigures {
  double iou = 0.0, iou_above = 0.0;  // whole grid; voxels with centre z >= 0 (above the table)
  double truth_covered = 0.0;         // true voxels the hull holds (a visual hull holds all)
  double true_voxels = 0, hull_voxels = 0;  // the hull's surface voxels counted half
};

// IoU with the hull's surface voxels counted half (min / max of the
// weights), the truth's voxels whole (centre inside or not).
VolumeFigures CompareVolumes(const VoxelGrid& grid, const std::vector<uint8_t>& truth, const std::vector<uint8_t>& hull) {
  VolumeFigures f;
  double inter = 0, uni = 0, inter_above = 0, uni_above = 0, true_count = 0, hull_count = 0;
  for (int k = 0; k < grid.dims.z(); ++k) {
    const bool above = grid.Center(0, 0, k).z() >= 0.0;
    for (int j = 0; j < grid.dims.y(); ++j)
      for (int i = 0; i < grid.dims.x(); ++i) {
        const size_t n = grid.Index(i, j, k);
        const double t = truth[n] ? 1.0 : 0.0, h = 0.5 * hull[n];
        inter += std::min(t, h);
        uni += std::max(t, h);
        true_count += t;
        hull_count += h;
        if (above) {
          inter_above += std::min(t, h);
          uni_above += std::max(t, h);
        }
      }
  }
  f.true_voxels = true_count;
  f.hull_voxels = hull_count;
  f.iou = uni > 0 ? inter / uni : 0.0;
  f.iou_above = uni_above > 0 ? inter_above / uni_above : 0.0;
  f.truth_covered = true_count > 0 ? inter / true_count : 0.0;
  return f;
}

// The scored result of one step of benchmark 2.
struct Row {
  std::string name;
  double seconds = 0.0;
  size_t points = 0;
  CloudAccuracy at[3];  // kTauFractions
  std::optional<VolumeFigures> volume;
};

Row Score(const std::string& name, double seconds, const std::vector<Eigen::Vector3d>& points_model,
          const std::vector<Eigen::Vector3d>& reference_model, double size_model) {
  Row row;
  row.name = name;
  row.seconds = seconds;
  row.points = points_model.size();
  for (int t = 0; t < 3; ++t) row.at[t] = EvaluatePointCloud(points_model, reference_model, kTauFractions[t] * size_model);
  return row;
}

// Points uniform on the mesh (model coordinates): all, and those off its
// base. The truth has no base (SampleSurface leaves out what rests on the
// table, which no view sees), so a hull cut at the table is also scored
// without the samples of its flat base: within `base_band` (metres) of the
// table, their normal pointing down. A copy: Open3D's sampler computes
// triangle normals in place.
std::pair<std::vector<Eigen::Vector3d>, std::vector<Eigen::Vector3d>> HullSamples(
    open3d::geometry::TriangleMesh mesh_model, const Sim3d& model_from_world, size_t count, double base_band) {
  open3d::utility::random::Seed(11);
  const std::shared_ptr<open3d::geometry::PointCloud> samples = mesh_model.SamplePointsUniformly(count);
  std::vector<Eigen::Vector3d> off_base;
  for (size_t i = 0; i < samples->points_.size(); ++i) {
    const Eigen::Vector3d p = samples->points_[i];
    const bool on_base = samples->HasNormals() && model_from_world.ApplyInverse(p).z() < base_band &&
                         (model_from_world.rotation.inverse() * samples->normals_[i]).z() < -0.7;
    if (!on_base) off_base.push_back(p);
  }
  return {samples->points_, off_base};
}

open3d::geometry::TriangleMesh ToWorld(open3d::geometry::TriangleMesh mesh, const Sim3d& model_from_world) {
  for (Eigen::Vector3d& v : mesh.vertices_) v = model_from_world.ApplyInverse(v);
  return mesh;
}

StatusOr<HullSessionReport> TimedHull(const std::string& dir, const HullSessionOptions& options, double* seconds) {
  const Clock::time_point start = Clock::now();
  StatusOr<HullSessionReport> report = HullSession(dir, options, Progress);
  *seconds = SecondsSince(start);
  return report;
}

int Fail(const Status& status) {
  std::fprintf(stderr, "bench_silhouettes: %s\n", status.ToString().c_str());
  return 1;
}

int Benchmark2(const std::string& work, int views, int width, int height, int depth, double voxel_fraction,
               double photo_threshold) {
  SyntheticSceneOptions scene;
  scene.object = SyntheticSceneOptions::Object::kPlain;
  const SyntheticWorld world(scene);
  if (!CheckInsideTest(world)) {
    std::printf("benchmark 2: the inside test failed its known points: no volume figures trusted\n");
    return 1;
  }
  const std::string dir =
      work + "/plain_" + std::to_string(views) + "_" + std::to_string(width) + "x" + std::to_string(height);
  Clock::time_point start = Clock::now();
  StatusOr<SyntheticSessionTruth> truth = PlainSession(dir, world, views, width, height);
  if (!truth.ok()) return Fail(truth.status());
  std::printf("benchmark 2: session %s, %d views %dx%d of the plain object, true masks (%.1f s)\n", dir.c_str(), views,
              width, height, SecondsSince(start));
  const Sim3d& model_from_world = truth->model_from_world;
  std::vector<Eigen::Vector3d> reference;
  for (const SurfaceSample& s : world.SampleSurface(200000, 11, true))
    reference.push_back(model_from_world.Apply(s.position));
  const double size_model = truth->object_dimensions_mm.maxCoeff() / 1000.0 * model_from_world.scale;
  const size_t hull_samples = 200000;
  std::error_code ec;
  fs::remove_all(fs::path(dir) / "dense", ec);
  fs::remove_all(fs::path(dir) / "hull", ec);
  std::vector<Row> rows;

  // (a) The dense cloud alone, masks used.
  DenseOptions dense;
  dense.backend = DenseBackend::kCpu;
  dense.use_masks = true;
  start = Clock::now();
  StatusOr<DenseSummary> summary = RunDenseReconstruction(dir, dense, Progress);
  const double dense_s = SecondsSince(start);
  if (!summary.ok()) return Fail(summary.status());
  StatusOr<open3d::geometry::PointCloud> fused = ReadCloudPly(summary->fused_path);
  if (!fused.ok()) return Fail(fused.status());
  rows.push_back(Score("(a) dense cloud alone (masks)", dense_s, fused->points_, reference, size_model));

  // (b) The visual hull.
  HullSessionOptions hull_options;
  hull_options.hull.max_depth = depth;
  double seconds = 0.0;
  StatusOr<HullSessionReport> visual = TimedHull(dir, hull_options, &seconds);
  if (!visual.ok()) return Fail(visual.status());
  StatusOr<open3d::geometry::TriangleMesh> visual_mesh = ReadMeshPly(visual->mesh_path);
  if (!visual_mesh.ok()) return Fail(visual_mesh.status());
  std::printf("visual hull: depth %d, cell %.2f mm, carve %.2f s, mesh %.2f s, colour %.2f s, %zu triangles, %s\n",
              depth, visual->cell_size / model_from_world.scale * 1000, visual->stats.seconds, visual->mesh_seconds,
              visual->color_seconds, visual->triangles, visual->watertight ? "closed" : "NOT closed");
  for (const InconsistentMask& m : visual->inconsistent_masks)
    std::printf("  mask check: %s contradicted%s\n", m.check.name.c_str(), m.left_out ? ", left out" : "");
  if (visual->support_source.empty()) {
    std::printf("benchmark 2: the visual hull was not cut at the table (no support known)\n");
    return 1;
  }
  const double base_band = 1.5 * visual->cell_size / model_from_world.scale;
  {
    const auto [all, off_base] = HullSamples(*visual_mesh, model_from_world, hull_samples, base_band);
    rows.push_back(Score("(b) visual hull", seconds, all, reference, size_model));
    rows.push_back(Score("(b) visual hull without its base", seconds, off_base, reference, size_model));
  }
  {
    // Where the hull falls short: true points farther than tau from it (the
    // concavities no silhouette shows), and how many of them the dense cloud
    // has a point for (what a depth-map carve of the hull could recover at best).
    const auto [all, off_base] = HullSamples(*visual_mesh, model_from_world, hull_samples, base_band);
    open3d::geometry::PointCloud hull_cloud, dense_cloud;
    hull_cloud.points_ = off_base;
    dense_cloud.points_ = fused->points_;
    open3d::geometry::KDTreeFlann hull_tree(hull_cloud), dense_tree(dense_cloud);
    const double tau = 0.01 * size_model;
    size_t missed = 0, missed_dense = 0;
    std::vector<int> idx(1);
    std::vector<double> d2(1);
    for (const Eigen::Vector3d& r : reference) {
      hull_tree.SearchKNN(r, 1, idx, d2);
      if (d2[0] <= tau * tau) continue;
      ++missed;
      dense_tree.SearchKNN(r, 1, idx, d2);
      if (d2[0] <= tau * tau) ++missed_dense;
    }
    std::printf("visual hull: %zu of %zu true points (%.1f %%) farther than tau = 1 %% from it (concavities); the dense "
                "cloud has a point within tau for %zu of them (%.1f %%)\n",
                missed, reference.size(), 100.0 * missed / reference.size(), missed_dense,
                missed ? 100.0 * missed_dense / missed : 0.0);
  }
  // The same hull carved under the table too (`hull --no-support-cut`):
  // the cone under the base that no view from above can carve.
  hull_options.cut_at_support = false;
  double uncut_seconds = 0.0;
  StatusOr<HullSessionReport> uncut = TimedHull(dir, hull_options, &uncut_seconds);
  if (!uncut.ok()) return Fail(uncut.status());
  StatusOr<open3d::geometry::TriangleMesh> uncut_mesh = ReadMeshPly(uncut->mesh_path);
  if (!uncut_mesh.ok()) return Fail(uncut_mesh.status());
  rows.push_back(Score("(b') visual hull not cut at the table", uncut_seconds,
                       HullSamples(*uncut_mesh, model_from_world, hull_samples, base_band).first, reference,
                       size_model));
  hull_options.cut_at_support = true;

  // (c) The photo hull (its visual hull is carved again inside the call).
  hull_options.photo = true;
  hull_options.photo_hull.max_color_stddev = photo_threshold;
  StatusOr<HullSessionReport> photo = TimedHull(dir, hull_options, &seconds);
  if (!photo.ok()) return Fail(photo.status());
  StatusOr<open3d::geometry::TriangleMesh> photo_mesh = ReadMeshPly(photo->mesh_path);
  if (!photo_mesh.ok()) return Fail(photo_mesh.status());
  std::printf("photo hull: %d sweeps, %lld cells carved (%lld kept by the silhouettes), volume %.4g -> %.4g "
              "(model units), %.2f s; %zu triangles, %s\n",
              photo->photo_stats.sweeps, static_cast<long long>(photo->photo_stats.carved),
              static_cast<long long>(photo->photo_stats.kept_by_silhouettes), photo->photo_stats.volume_before,
              photo->photo_stats.volume_after, photo->photo_stats.seconds, photo->triangles,
              photo->watertight ? "closed" : "NOT closed");
  {
    const auto [all, off_base] = HullSamples(*photo_mesh, model_from_world, hull_samples, base_band);
    rows.push_back(Score("(c) photo hull", seconds, all, reference, size_model));
    rows.push_back(Score("(c) photo hull without its base", seconds, off_base, reference, size_model));
  }

  // (d) The filled cloud: the dense cloud's holes filled in the visual hull's shell.
  hull_options.photo = false;
  hull_options.fill = true;
  StatusOr<HullSessionReport> filled = TimedHull(dir, hull_options, &seconds);
  if (!filled.ok()) return Fail(filled.status());
  StatusOr<open3d::geometry::PointCloud> filled_cloud = ReadCloudPly(filled->filled_path);
  if (!filled_cloud.ok()) return Fail(filled_cloud.status());
  const PlausiblePointsStats& fs_stats = filled->fill_stats;
  std::printf("filled cloud (%s): %lld dense points, %lld hole cells, %lld candidates, %lld kept, %lld merged, "
              "fill %.2f s (the call %.2f s with its hull)\n",
              filled->dense_path.c_str(), static_cast<long long>(fs_stats.dense_points),
              static_cast<long long>(fs_stats.hole_cells), static_cast<long long>(fs_stats.candidates),
              static_cast<long long>(fs_stats.plausible), static_cast<long long>(fs_stats.merged_points),
              fs_stats.seconds, seconds);
  rows.push_back(Score("(d) filled cloud", fs_stats.seconds, filled_cloud->points_, reference, size_model));

  // Volume IoU of (b), (c) on a common world grid around the truth and both hulls.
  start = Clock::now();
  const open3d::geometry::TriangleMesh visual_world = ToWorld(*visual_mesh, model_from_world);
  const open3d::geometry::TriangleMesh photo_world = ToWorld(*photo_mesh, model_from_world);
  Eigen::AlignedBox3d bounds = world.ObjectBounds();
  for (const auto* mesh : {&visual_world, &photo_world}) {
    bounds.extend(mesh->GetMinBound());
    bounds.extend(mesh->GetMaxBound());
  }
  VoxelGrid grid;
  grid.voxel = voxel_fraction * truth->object_dimensions_mm.maxCoeff() / 1000.0;
  grid.origin = bounds.min() - Eigen::Vector3d::Constant(2 * grid.voxel);
  grid.dims = ((bounds.sizes() / grid.voxel).array().ceil() + 4).cast<int>();
  int bad_rows = 0;
  const std::vector<uint8_t> truth_occupancy = TrueOccupancy(world, grid, &bad_rows);
  const VolumeFigures visual_volume = CompareVolumes(grid, truth_occupancy, MeshOccupancy(visual_world, grid));
  const VolumeFigures photo_volume = CompareVolumes(grid, truth_occupancy, MeshOccupancy(photo_world, grid));
  const double cm3 = std::pow(grid.voxel * 100, 3), model_cm3 = 1e6 / std::pow(model_from_world.scale, 3);
  std::printf("volume grid: %d x %d x %d voxels of %.2f mm (%.1f %% of the object size), %d rows of %d without a "
              "consistent ray, %.1f s; true solid %.1f cm3, visual hull %.1f cm3 (its octree: %.1f), photo hull %.1f cm3 "
              "(octree %.1f); true voxels inside the visual hull %.4f, inside the photo hull %.4f\n",
              grid.dims.x(), grid.dims.y(), grid.dims.z(), grid.voxel * 1000, 100 * voxel_fraction, bad_rows,
              grid.dims.y() * grid.dims.z(), SecondsSince(start), visual_volume.true_voxels * cm3,
              visual_volume.hull_voxels * cm3, visual->volume * model_cm3, photo_volume.hull_voxels * cm3,
              photo->photo_stats.volume_after * model_cm3, visual_volume.truth_covered,
              photo_volume.truth_covered);
  rows[1].volume = rows[2].volume = visual_volume;
  rows[4].volume = rows[5].volume = photo_volume;

  std::printf("\nobject size %.1f mm; tau = 0.5 / 1 / 2 %% = %.2f / %.2f / %.2f mm; load average %s\n",
              truth->object_dimensions_mm.maxCoeff(), 0.005 * truth->object_dimensions_mm.maxCoeff(),
              0.01 * truth->object_dimensions_mm.maxCoeff(), 0.02 * truth->object_dimensions_mm.maxCoeff(),
              bench::LoadAverage().c_str());
  std::printf("| step | s | points | acc 1 %% | comp 1 %% | F 0.5 %% | F 1 %% | F 2 %% | IoU | IoU above table |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    std::string iou = "", iou_above = "";
    if (r.volume) {
      char buffer[32];
      std::snprintf(buffer, sizeof(buffer), "%.3f", r.volume->iou);
      iou = buffer;
      std::snprintf(buffer, sizeof(buffer), "%.3f", r.volume->iou_above);
      iou_above = buffer;
    }
    std::printf("| %s | %.1f | %zu | %.3f | %.3f | %.3f | %.3f | %.3f | %s | %s |\n", r.name.c_str(), r.seconds,
                r.points, r.at[1].accuracy, r.at[1].completeness, r.at[0].fscore, r.at[1].fscore, r.at[2].fscore,
                iou.c_str(), iou_above.c_str());
  }
  std::printf("(s: dense = the whole dense step; hulls = the whole `hull` call (masks check, carve, mesh, colours; "
              "the photo hull's includes its visual hull); filled = the fill step alone)\n");
  const double dense_f = rows[0].at[1].fscore;
  for (const int r : {1, 2, 4, 5})
    std::printf("goal F >= %.1f at 1 %%, %s: %s (F %.3f; dense alone %.3f)\n", kGoalF, rows[r].name.c_str() + 4,
                rows[r].at[1].fscore >= kGoalF ? "met" : "NOT met", rows[r].at[1].fscore, dense_f);
  return 0;
}

int Benchmark5(const std::string& work, int views, int width, int height, int depth, int photo_depth) {
  SyntheticSceneOptions scene;
  scene.object = SyntheticSceneOptions::Object::kPlain;
  const SyntheticWorld world(scene);
  const std::string dir =
      work + "/plain_" + std::to_string(views) + "_" + std::to_string(width) + "x" + std::to_string(height);
  Clock::time_point start = Clock::now();
  StatusOr<SyntheticSessionTruth> truth = PlainSession(dir, world, views, width, height);
  if (!truth.ok()) return Fail(truth.status());
  std::printf("\nbenchmark 5: session %s, %d views %dx%d (%.2f MP) of the plain object, true masks (%.1f s); load "
              "average %s\n",
              dir.c_str(), views, width, height, width * height / 1e6, SecondsSince(start),
              bench::LoadAverage().c_str());
  std::printf("| hull | depth | cells labelled | carve s | mesh s | carve + mesh s | colours s | whole call s | "
              "triangles | closed |\n|---|---|---|---|---|---|---|---|---|---|\n");
  HullSessionOptions options;
  options.hull.max_depth = depth;
  double seconds = 0.0;
  StatusOr<HullSessionReport> visual = TimedHull(dir, options, &seconds);
  if (!visual.ok()) return Fail(visual.status());
  const double carve_mesh = visual->stats.seconds + visual->mesh_seconds;
  std::printf("| visual | %d | %lld | %.2f | %.2f | %.2f | %.2f | %.2f | %zu | %s |\n", depth,
              static_cast<long long>(visual->stats.cells_labelled), visual->stats.seconds, visual->mesh_seconds,
              carve_mesh, visual->color_seconds, seconds, visual->triangles, visual->watertight ? "yes" : "NO");
  options.hull.max_depth = photo_depth;
  options.photo = true;
  StatusOr<HullSessionReport> photo = TimedHull(dir, options, &seconds);
  if (!photo.ok()) return Fail(photo.status());
  std::printf("| photo (%d sweeps, %lld cells carved, photo step %.2f s) | %d | %lld | %.2f | %.2f | %.2f | %.2f | "
              "%.2f | %zu | %s |\n",
              photo->photo_stats.sweeps, static_cast<long long>(photo->photo_stats.carved), photo->photo_stats.seconds,
              photo_depth, static_cast<long long>(photo->stats.cells_labelled), photo->stats.seconds,
              photo->mesh_seconds, photo->stats.seconds + photo->mesh_seconds, photo->color_seconds, seconds,
              photo->triangles, photo->watertight ? "yes" : "NO");
  std::printf("goal: %d shots at %.2f MP, depth %d, carve + mesh <= 30 s on 2 cores: %s (%.2f s)\n", views,
              width * height / 1e6, depth, carve_mesh <= 30.0 ? "met" : "NOT met", carve_mesh);
  return 0;
}

int Main(int argc, char** argv) {
  CLI::App app("Issue 14, benchmarks 2 and 5: hull, photo hull, filled cloud on the plain object");
  std::string work = (fs::temp_directory_path() / "vs_bench_silhouettes").string();
  int views = 24, width = 640, height = 480, depth = 7;
  int b5_views = 50, b5_width = 1152, b5_height = 864, b5_depth = 8, b5_photo_depth = 7;
  double voxel_fraction = 0.005;
  double photo_threshold = PhotoHullOptions().max_color_stddev;
  bool run_b2 = true, run_b5 = true;
  app.add_option("--dir", work, "work folder (sessions are kept and reused)")->capture_default_str();
  app.add_option("--views", views, "benchmark 2: views (3/5 on the lower ring)")->capture_default_str();
  app.add_option("--width", width, "benchmark 2: image width")->capture_default_str();
  app.add_option("--height", height, "benchmark 2: image height")->capture_default_str();
  app.add_option("--depth", depth, "benchmark 2: octree depth")->capture_default_str();
  app.add_option("--voxel", voxel_fraction, "benchmark 2: IoU voxel, fraction of the object size")->capture_default_str();
  app.add_option("--photo-threshold", photo_threshold,
                 "benchmark 2: the photo hull's colour standard deviation threshold (hull --photo-threshold)")
      ->capture_default_str();
  app.add_option("--b5-views", b5_views, "benchmark 5: views")->capture_default_str();
  app.add_option("--b5-width", b5_width, "benchmark 5: image width")->capture_default_str();
  app.add_option("--b5-height", b5_height, "benchmark 5: image height")->capture_default_str();
  app.add_option("--b5-depth", b5_depth, "benchmark 5: visual hull depth")->capture_default_str();
  app.add_option("--b5-photo-depth", b5_photo_depth, "benchmark 5: photo hull depth")->capture_default_str();
  app.add_flag("!--no-b2", run_b2, "skip benchmark 2");
  app.add_flag("!--no-b5", run_b5, "skip benchmark 5");
  CLI11_PARSE(app, argc, argv);
  int rc = 0;
  if (run_b2) rc |= Benchmark2(work, views, width, height, depth, voxel_fraction, photo_threshold);
  if (run_b5) rc |= Benchmark5(work, b5_views, b5_width, b5_height, b5_depth, b5_photo_depth);
  return rc;
}

}  // namespace
}  // namespace viewsphere

int main(int argc, char** argv) { return viewsphere::Main(argc, argv); }
