#include "recon/hull/plausible_points.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <unordered_set>

#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>

#include "recon/hull/hull_camera.h"

namespace viewsphere {
namespace {

const Eigen::Vector3i kFaces[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};

Eigen::Vector3i CellOf(const Eigen::Vector3d& grid) {
  return Eigen::Vector3i(static_cast<int>(std::floor(grid.x())), static_cast<int>(std::floor(grid.y())),
                         static_cast<int>(std::floor(grid.z())));
}

// Exit parameter of the ray g + t d from the box [lo, lo + size)^3 (slabs).
double LeafExit(const Eigen::Vector3d& g, const Eigen::Vector3d& d, const Eigen::Vector3i& lo, int size) {
  double exit = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    if (d[axis] > 1e-12) exit = std::min(exit, (lo[axis] + size - g[axis]) / d[axis]);
    if (d[axis] < -1e-12) exit = std::min(exit, (lo[axis] - g[axis]) / d[axis]);
  }
  return exit;
}

}  // namespace

struct PlausibilityTest::Impl {
  const HullGrid* grid = nullptr;
  const std::vector<HullView>* views = nullptr;
  std::vector<HullCamera> cameras;
  std::vector<std::optional<HullCamera>> depth_cameras;
  std::vector<cv::Mat> depths;
  PlausiblePointsOptions options;

  // Whether the hull hides the point from the camera at `eye`: on the way to
  // it, the ray leaves the hull (within the shell and a margin) and enters it
  // again. Marched on the finest grid, white leaves crossed in one step.
  bool HullHides(const Eigen::Vector3d& x, const Eigen::Vector3d& eye) const {
    const VisualHull& hull = grid->hull();
    const Eigen::Vector3d g0 = hull.ModelToGrid(x), g1 = hull.ModelToGrid(eye);
    const double length = (g1 - g0).norm();
    if (length < 1e-9) return false;
    const Eigen::Vector3d d = (g1 - g0) / length;  // unit steps of one cell
    const double inside_limit = options.shell_cells + 2.0;
    const int n = grid->size();
    bool left = false;
    for (double t = 0.0; t < length;) {
      const Eigen::Vector3d g = g0 + t * d;
      if ((g.array() < 0.0).any() || (g.array() >= n).any()) return false;  // out of the grid: nothing more in the way
      const Eigen::Vector3i cell = CellOf(g);
      const bool occupied = grid->Occupied(cell);
      if (!left) {
        if (!occupied) left = true;
        else if (t > inside_limit) return true;  // through more of the hull than the shell: its material is in the way
        t += 0.5;
        continue;
      }
      if (occupied) return true;
      const VisualHull::Leaf leaf = hull.LeafAt(cell);
      if (leaf.label == HullLabel::kWhite && leaf.size > 1)
        t += std::max(LeafExit(g, d, leaf.origin, leaf.size), 0.0) + 1e-6;
      else
        t += 0.5;
    }
    return false;
  }

  Plausibility Evaluate(const Eigen::Vector3d& x) const {
    Plausibility out;
    const double cell = grid->hull().cell_size();
    struct Seen {
      Eigen::Vector3d bgr;
      bool object;
      size_t view;
    };
    std::vector<Seen> seen;
    for (size_t v = 0; v < cameras.size(); ++v) {
      const HullCamera& camera = cameras[v];
      Eigen::Vector2d pixel;
      double z = 0.0;
      if (!camera.Project(x, &pixel, &z)) continue;
      const int c = static_cast<int>(std::floor(pixel.x())), r = static_cast<int>(std::floor(pixel.y()));
      if (c < 0 || r < 0 || c >= camera.width() || r >= camera.height()) continue;
      bool decided = false, hidden = false;
      if (depth_cameras[v]) {
        Eigen::Vector2d dp;
        double dz = 0.0;
        if (depth_cameras[v]->Project(x, &dp, &dz)) {
          const int dc = static_cast<int>(std::floor(dp.x())), dr = static_cast<int>(std::floor(dp.y()));
          if (dc >= 0 && dr >= 0 && dc < depths[v].cols && dr < depths[v].rows) {
            const float depth = depths[v].at<float>(dr, dc);
            if (depth > 0.0f) {
              decided = true;
              hidden = dz > depth + options.depth_tolerance_cells * cell;
            }
          }
        }
      }
      if (!decided) hidden = HullHides(x, camera.Center());
      if (hidden) continue;
      const cv::Vec3b bgr = (*views)[v].image.at<cv::Vec3b>(r, c);
      seen.push_back({Eigen::Vector3d(bgr[0], bgr[1], bgr[2]), (*views)[v].mask.at<uint8_t>(r, c) > 127, v});
    }
    out.visible = static_cast<int>(seen.size());
    for (const Seen& s : seen) out.seen_by.push_back(static_cast<int>(s.view));
    if (seen.empty()) return out;
    Eigen::Vector3d median;
    for (int ch = 0; ch < 3; ++ch) {
      std::vector<double> values;
      for (const Seen& s : seen) values.push_back(s.bgr[ch]);
      std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
      median[ch] = values[values.size() / 2];
    }
    Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum_sq = Eigen::Vector3d::Zero(), toward = Eigen::Vector3d::Zero();
    for (const Seen& s : seen) {
      if (!s.object || (s.bgr - median).cwiseAbs().maxCoeff() > options.max_color_distance) continue;
      ++out.agreeing;
      sum += s.bgr;
      sum_sq += s.bgr.cwiseProduct(s.bgr);
      toward += (cameras[s.view].Center() - x).normalized();
    }
    out.plausibility = static_cast<double>(out.agreeing) / out.visible;
    if (out.agreeing == 0) return out;
    const Eigen::Vector3d mean = sum / out.agreeing;
    out.spread = std::sqrt(std::max((sum_sq / out.agreeing - mean.cwiseProduct(mean)).maxCoeff(), 0.0));
    out.color_rgb = Eigen::Vector3d(mean[2], mean[1], mean[0]) / 255.0;
    out.toward_views = toward.normalized();
    return out;
  }
};

Status PlausiblePointsOptions::Check() const {
  if (shell_cells < 1 || shell_cells > 64) return Status(StatusCode::kInvalidArgument, "shell_cells must be in [1, 64]");
  if (!(hole_radius_cells > 0.0)) return Status(StatusCode::kInvalidArgument, "hole_radius_cells must be positive");
  if (candidates_per_cell < 1) return Status(StatusCode::kInvalidArgument, "candidates_per_cell must be at least 1");
  if (!(max_color_distance > 0.0 && max_color_distance < 255.0))
    return Status(StatusCode::kInvalidArgument, "max_color_distance must be in (0, 255)");
  if (min_views < 2) return Status(StatusCode::kInvalidArgument, "plausible points need min_views >= 2");
  if (!(min_plausibility > 0.0 && min_plausibility <= 1.0))
    return Status(StatusCode::kInvalidArgument, "min_plausibility must be in (0, 1]");
  if (!(depth_tolerance_cells >= 0.0)) return Status(StatusCode::kInvalidArgument, "depth_tolerance_cells must be >= 0");
  if (jitter_rounds < 0 || !(jitter_cells > 0.0))
    return Status(StatusCode::kInvalidArgument, "jitter needs rounds >= 0 and a positive step");
  if (!(merge_voxel_cells >= 0.0)) return Status(StatusCode::kInvalidArgument, "merge_voxel_cells must be >= 0");
  return Status::Ok();
}

StatusOr<PlausibilityTest> PlausibilityTest::Make(const HullGrid& grid, const std::vector<HullView>& views,
                                                  const std::vector<HullDepthMap>& depth_maps,
                                                  const PlausiblePointsOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  StatusOr<std::vector<HullCamera>> cameras = ColorViewCameras(views);
  if (!cameras.ok()) return cameras.status();
  if (!depth_maps.empty() && depth_maps.size() != views.size())
    return Status(StatusCode::kInvalidArgument, "plausible points need one depth map per view (an empty one where "
                                                "none) or none at all; got " +
                                                    std::to_string(depth_maps.size()) + " for " +
                                                    std::to_string(views.size()) + " views");
  auto impl = std::make_shared<Impl>();
  impl->grid = &grid;
  impl->views = &views;
  impl->cameras = std::move(*cameras);
  impl->options = options;
  impl->depth_cameras.resize(views.size());
  impl->depths.resize(views.size());
  for (size_t v = 0; v < depth_maps.size(); ++v) {
    const HullDepthMap& map = depth_maps[v];
    if (map.depth.empty()) continue;
    if (map.depth.type() != CV_32FC1 || map.depth.cols != map.camera.width || map.depth.rows != map.camera.height)
      return Status(StatusCode::kInvalidArgument, "the depth map of " + views[v].name +
                                                      " is not a one-channel float image of its camera's size " +
                                                      std::to_string(map.camera.width) + "x" +
                                                      std::to_string(map.camera.height));
    StatusOr<HullCamera> camera = HullCamera::Make(map.camera, map.cam_from_world);
    if (!camera.ok()) return Status(camera.status().code(), views[v].name + "'s depth map: " + camera.status().message());
    impl->depth_cameras[v] = *camera;
    impl->depths[v] = map.depth;
  }
  PlausibilityTest out;
  out.impl_ = std::move(impl);
  return out;
}

Plausibility PlausibilityTest::Evaluate(const Eigen::Vector3d& x_model) const { return impl_->Evaluate(x_model); }

StatusOr<PlausiblePoints> FillPlausiblePoints(const HullGrid& grid, const std::vector<HullView>& views,
                                              const std::vector<HullDepthMap>& depth_maps,
                                              const open3d::geometry::PointCloud& dense,
                                              const PlausiblePointsOptions& options,
                                              const std::function<void(const std::string&)>& progress) {
  StatusOr<PlausibilityTest> test = PlausibilityTest::Make(grid, views, depth_maps, options);
  if (!test.ok()) return test.status();
  const auto start = std::chrono::steady_clock::now();
  auto say = [&progress](const std::string& line) {
    if (progress) progress(line);
  };
  PlausiblePoints out;
  PlausiblePointsStats& stats = out.stats;
  for (const HullDepthMap& map : depth_maps) stats.views_with_depth += !map.depth.empty();
  stats.dense_points = static_cast<int64_t>(dense.points_.size());
  const VisualHull& hull = grid.hull();
  const double cell = hull.cell_size();

  // The shell: breadth-first from the surface cells into the solid.
  std::vector<Eigen::Vector3i> layer = grid.SurfaceCells();
  if (layer.empty())
    return Status(StatusCode::kFailedPrecondition, "the hull has no surface: nothing to fill plausible points in");
  std::unordered_set<int64_t> in_shell;
  std::vector<Eigen::Vector3i> shell;
  for (const Eigen::Vector3i& c : layer) in_shell.insert(grid.Key(c));
  for (int depth = 0; depth < options.shell_cells && !layer.empty(); ++depth) {
    shell.insert(shell.end(), layer.begin(), layer.end());
    std::vector<Eigen::Vector3i> next;
    for (const Eigen::Vector3i& c : layer)
      for (const Eigen::Vector3i& face : kFaces) {
        const Eigen::Vector3i q = c + face;
        if (grid.Occupied(q) && in_shell.insert(grid.Key(q)).second) next.push_back(q);
      }
    layer = std::move(next);
  }
  stats.shell_cells = static_cast<int64_t>(shell.size());

  // Holes: shell cells with no dense point near.
  open3d::geometry::KDTreeFlann tree;
  const bool have_dense = !dense.points_.empty();
  if (have_dense) tree.SetGeometry(dense);
  const double radius = options.hole_radius_cells * cell;
  auto nearest_distance = [&](const Eigen::Vector3d& x) {
    if (!have_dense) return std::numeric_limits<double>::infinity();
    std::vector<int> index(1);
    std::vector<double> distance2(1);
    if (tree.SearchKNN(x, 1, index, distance2) < 1) return std::numeric_limits<double>::infinity();
    return std::sqrt(distance2[0]);
  };
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> candidates;
  const double half_diagonal = 0.5 * std::sqrt(3.0) * cell;
  for (const Eigen::Vector3i& c : shell) {
    const double d = nearest_distance(grid.CellCenter(c));
    if (d < radius - half_diagonal) continue;  // no point of this cell is in a hole
    ++stats.hole_cells;
    for (int k = 0; k < options.candidates_per_cell; ++k) {
      const Eigen::Vector3d x =
          hull.GridToModel(c.cast<double>() + Eigen::Vector3d(unit(rng), unit(rng), unit(rng)));
      if (d < radius + half_diagonal && nearest_distance(x) < radius) continue;
      candidates.push_back(x);
    }
  }
  stats.candidates = static_cast<int64_t>(candidates.size());
  say("plausible points: " + std::to_string(stats.shell_cells) + " shell cells, " + std::to_string(stats.hole_cells) +
      " in holes of the dense cloud, " + std::to_string(candidates.size()) + " candidates");

  std::vector<Plausibility> verdicts(candidates.size());
  cv::parallel_for_(cv::Range(0, static_cast<int>(candidates.size())), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) verdicts[i] = test->Evaluate(candidates[i]);
  });
  auto accepted = [&](const Plausibility& p) {
    return p.agreeing >= options.min_views && p.plausibility >= options.min_plausibility;
  };
  std::vector<Eigen::Vector3d> kept;
  std::vector<Plausibility> kept_verdicts;
  for (size_t i = 0; i < candidates.size(); ++i)
    if (accepted(verdicts[i])) kept.push_back(candidates[i]), kept_verdicts.push_back(verdicts[i]);
  stats.plausible = static_cast<int64_t>(kept.size());

  // Jitter: seeded steps, drawn before the parallel evaluation, kept where
  // better and still in the shell and in a hole.
  std::normal_distribution<double> step(0.0, options.jitter_cells * cell);
  for (int round = 0; round < options.jitter_rounds; ++round) {
    std::vector<Eigen::Vector3d> moved(kept.size());
    for (size_t i = 0; i < kept.size(); ++i) moved[i] = kept[i] + Eigen::Vector3d(step(rng), step(rng), step(rng));
    std::vector<Plausibility> moved_verdicts(kept.size());
    cv::parallel_for_(cv::Range(0, static_cast<int>(kept.size())), [&](const cv::Range& range) {
      for (int i = range.start; i < range.end; ++i) moved_verdicts[i] = test->Evaluate(moved[i]);
    });
    for (size_t i = 0; i < kept.size(); ++i) {
      const Plausibility& now = kept_verdicts[i];
      const Plausibility& then = moved_verdicts[i];
      const bool better = then.plausibility > now.plausibility ||
                          (then.plausibility == now.plausibility && then.spread < now.spread);
      if (!better || !accepted(then)) continue;
      if (!in_shell.count(grid.Key(CellOf(hull.ModelToGrid(moved[i]))))) continue;
      if (nearest_distance(moved[i]) < radius) continue;
      kept[i] = moved[i], kept_verdicts[i] = then;
      ++stats.jitter_moves;
    }
  }

  out.added = std::make_shared<open3d::geometry::PointCloud>();
  out.added->points_ = kept;
  for (const Plausibility& p : kept_verdicts) out.added->colors_.push_back(p.color_rgb);
  if (kept.size() >= 3) {
    out.added->EstimateNormals(open3d::geometry::KDTreeSearchParamHybrid(5.0 * cell, 30));
  } else {
    out.added->normals_.assign(kept.size(), Eigen::Vector3d::Zero());
  }
  for (size_t i = 0; i < kept.size(); ++i) {
    Eigen::Vector3d& normal = out.added->normals_[i];
    if (normal.squaredNorm() < 1e-12) normal = kept_verdicts[i].toward_views;
    if (normal.dot(kept_verdicts[i].toward_views) < 0.0) normal = -normal;  // the surface faces the views that see it
  }

  open3d::geometry::PointCloud all = dense;
  if (!all.HasNormals()) all.normals_.assign(all.points_.size(), Eigen::Vector3d::Zero());
  if (!all.HasColors()) all.colors_.assign(all.points_.size(), Eigen::Vector3d::Constant(0.5));
  all += *out.added;
  double voxel = options.merge_voxel_cells * cell;
  if (voxel <= 0.0) {
    voxel = 0.5 * cell;
    if (dense.points_.size() >= 2) {
      std::vector<double> spacing = dense.ComputeNearestNeighborDistance();
      std::nth_element(spacing.begin(), spacing.begin() + spacing.size() / 2, spacing.end());
      if (spacing[spacing.size() / 2] > 0.0) voxel = spacing[spacing.size() / 2];
    }
  }
  out.merged = all.VoxelDownSample(voxel);
  for (Eigen::Vector3d& normal : out.merged->normals_)
    if (normal.squaredNorm() > 1e-12) normal.normalize();
  stats.merged_points = static_cast<int64_t>(out.merged->points_.size());
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  say("plausible points: " + std::to_string(stats.plausible) + " of " + std::to_string(stats.candidates) +
      " candidates kept; " + std::to_string(stats.merged_points) + " points merged with the dense cloud's " +
      std::to_string(stats.dense_points));
  return out;
}

}  // namespace viewsphere
