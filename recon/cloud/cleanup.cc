#include "recon/cloud/cleanup.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <numeric>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/utility/Random.h>

#include "capture/stats.h"

namespace viewsphere {
namespace {

using open3d::geometry::PointCloud;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Splits `alive` into kept and removed by `keep(point index)`; the stage gets
// the removed ones.
template <typename Keep>
void Partition(const Keep& keep, std::vector<size_t>* alive, CleanupStage* stage) {
  std::vector<size_t> kept;
  kept.reserve(alive->size());
  for (size_t index : *alive) (keep(index) ? kept : stage->removed).push_back(index);
  *alive = std::move(kept);
}

// Least-squares plane through the points (n.x + d = 0, |n| = 1).
Eigen::Vector4d FitPlane(const PointCloud& cloud, const std::vector<size_t>& indices) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i : indices) mean += cloud.points_[i];
  mean /= static_cast<double>(indices.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (size_t i : indices) {
    const Eigen::Vector3d d = cloud.points_[i] - mean;
    covariance += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  const Eigen::Vector3d normal = solver.eigenvectors().col(0).normalized();
  return Eigen::Vector4d(normal.x(), normal.y(), normal.z(), -normal.dot(mean));
}

double PlaneDistance(const Eigen::Vector4d& plane, const Eigen::Vector3d& x) { return plane.head<3>().dot(x) + plane[3]; }

std::string PlaneString(const Eigen::Vector4d& plane) {
  std::ostringstream out;
  out.precision(4);
  out << "plane n=(" << plane[0] << ", " << plane[1] << ", " << plane[2] << ") d=" << plane[3];
  return out.str();
}

// The support plane among `alive`: RANSAC on the candidates, accepted when it
// agrees with the volume (normal near the object z axis, height near
// support_z), else the next best plane (its inliers left out) is tried.
struct SupportPlane {
  Eigen::Vector4d plane;
  // Robust standard deviation of the residuals of the points it was fitted
  // to (within 3 RANSAC distances).
  double sigma = 0.0;
};

double ResidualSigma(const PointCloud& cloud, const std::vector<size_t>& indices, const Eigen::Vector4d& plane,
                     double band) {
  std::vector<double> residuals;
  for (size_t i : indices) {
    const double r = plane.head<3>().dot(cloud.points_[i]) + plane[3];
    if (std::abs(r) < band) residuals.push_back(r);
  }
  if (residuals.empty()) return 0.0;  // no point in the band: no spread
  const double centre = Median(residuals);
  for (double& r : residuals) r = std::abs(r - centre);
  return 1.4826 * Median(std::move(residuals));
}

std::optional<SupportPlane> FindSupportPlane(const PointCloud& cloud, const std::vector<size_t>& alive,
                                             const ObjectVolume* volume, double ransac_distance,
                                             const CleanupOptions& options, std::string* detail) {
  std::vector<size_t> candidates;
  const double height = volume ? volume->box_max.z() - volume->box_min.z() : 0.0;
  const bool know_support = volume != nullptr && std::isfinite(volume->support_z);
  if (volume == nullptr) {
    candidates = alive;
  } else {
    // The table around the object (cropped away or not), outside the box's
    // footprint: inside it the object's own lower walls, sampled more densely
    // than the table, would outvote it.
    std::vector<size_t> inside_footprint;
    for (size_t index = 0; index < cloud.points_.size(); ++index) {
      if (!volume->Contains(cloud.points_[index], options.plane_search_margin)) continue;
      const Eigen::Vector3d x = volume->ToObject(cloud.points_[index]);
      if (know_support && std::abs(x.z() - volume->support_z) > options.plane_band * height) continue;
      const bool in_footprint = (x.head<2>().array() >= volume->box_min.head<2>().array()).all() &&
                                (x.head<2>().array() <= volume->box_max.head<2>().array()).all();
      (in_footprint ? inside_footprint : candidates).push_back(index);
    }
    if (candidates.size() < 30) candidates.insert(candidates.end(), inside_footprint.begin(), inside_footprint.end());
  }
  const int max_tries = volume ? 3 : 1;
  for (int attempt = 0; attempt < max_tries; ++attempt) {
    if (candidates.size() < 30) {
      *detail = "no plane: " + std::to_string(candidates.size()) + " candidate points";
      return std::nullopt;
    }
    const std::shared_ptr<PointCloud> subset = cloud.SelectByIndex(candidates);
    const auto [model, inliers] = subset->SegmentPlane(ransac_distance, 3, options.plane_iterations);
    if (inliers.size() < 3) {
      *detail = "no plane found";
      return std::nullopt;
    }
    std::vector<size_t> inlier_indices;
    inlier_indices.reserve(inliers.size());
    for (size_t i : inliers) inlier_indices.push_back(candidates[i]);
    Eigen::Vector4d plane = FitPlane(cloud, inlier_indices);
    if (volume == nullptr) {
      if (inliers.size() < options.plane_min_fraction * static_cast<double>(alive.size())) {
        *detail = "largest plane holds only " + std::to_string(inliers.size()) + " points: no table removed";
        return std::nullopt;
      }
      return SupportPlane{plane, ResidualSigma(cloud, candidates, plane, 3.0 * ransac_distance)};
    }
    const Eigen::Vector3d up = volume->model_from_object.col(2);
    if (plane.head<3>().dot(up) < 0.0) plane = -plane;
    const double angle_deg = std::acos(std::clamp(plane.head<3>().dot(up), -1.0, 1.0)) * 180.0 / M_PI;
    // The centre sits -support_z above the table.
    const bool height_ok = !know_support ||
                           std::abs(PlaneDistance(plane, volume->center) + volume->support_z) <= options.plane_band * height;
    const bool below_centre = PlaneDistance(plane, volume->center) > 0.0;
    if (angle_deg <= options.plane_max_angle_deg && height_ok && below_centre) {
      return SupportPlane{plane, ResidualSigma(cloud, candidates, plane, 3.0 * ransac_distance)};
    }
    std::vector<char> is_inlier(cloud.points_.size(), 0);
    for (size_t index : inlier_indices) is_inlier[index] = 1;
    std::erase_if(candidates, [&](size_t index) { return is_inlier[index] != 0; });
    *detail = "planes found disagree with the object volume (last one " + std::to_string(angle_deg) + " deg off z)";
  }
  return std::nullopt;
}

}  // namespace

Status CleanupOptions::Check() const {
  if (!(crop_margin >= 0.0)) return Status(StatusCode::kInvalidArgument, "cleanup: crop_margin must be >= 0");
  if (outlier_neighbors < 2) return Status(StatusCode::kInvalidArgument, "cleanup: outlier_neighbors must be >= 2");
  if (!(outlier_std_ratio > 0.0)) return Status(StatusCode::kInvalidArgument, "cleanup: outlier_std_ratio must be > 0");
  if (!(plane_distance_spacings > 0.0))
    return Status(StatusCode::kInvalidArgument, "cleanup: plane_distance_spacings must be > 0");
  if (plane_iterations < 1) return Status(StatusCode::kInvalidArgument, "cleanup: plane_iterations must be >= 1");
  if (!(plane_max_angle_deg > 0.0 && plane_max_angle_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "cleanup: plane_max_angle_deg must be in (0, 90]");
  if (!(plane_band > 0.0)) return Status(StatusCode::kInvalidArgument, "cleanup: plane_band must be > 0");
  if (!(plane_search_margin >= 0.0))
    return Status(StatusCode::kInvalidArgument, "cleanup: plane_search_margin must be >= 0");
  if (!(plane_min_fraction >= 0.0 && plane_min_fraction <= 1.0))
    return Status(StatusCode::kInvalidArgument, "cleanup: plane_min_fraction must be in [0, 1]");
  if (!(plane_thickness_sigmas > 0.0))
    return Status(StatusCode::kInvalidArgument, "cleanup: plane_thickness_sigmas must be > 0");
  if (!(cluster_eps_spacings > 0.0)) return Status(StatusCode::kInvalidArgument, "cleanup: cluster_eps_spacings must be > 0");
  if (cluster_min_points < 1) return Status(StatusCode::kInvalidArgument, "cleanup: cluster_min_points must be >= 1");
  if (!(cluster_min_fraction >= 0.0 && cluster_min_fraction <= 1.0))
    return Status(StatusCode::kInvalidArgument, "cleanup: cluster_min_fraction must be in [0, 1]");
  if (min_points < 10) return Status(StatusCode::kInvalidArgument, "cleanup: min_points must be >= 10");
  return Status::Ok();
}

double MedianPointSpacing(const PointCloud& cloud, size_t max_samples) {
  const size_t n = cloud.points_.size();
  if (n < 2 || max_samples == 0) return 0.0;
  open3d::geometry::KDTreeFlann tree(cloud);
  const size_t step = std::max<size_t>(1, n / max_samples);
  std::vector<double> distances;
  distances.reserve(n / step + 1);
  std::vector<int> indices;
  std::vector<double> squared;
  for (size_t i = 0; i < n; i += step) {
    // The nearest neighbour of a point is itself; ask for two.
    if (tree.SearchKNN(cloud.points_[i], 2, indices, squared) == 2) distances.push_back(std::sqrt(squared[1]));
  }
  return distances.empty() ? 0.0 : Median(std::move(distances));
}

StatusOr<CleanupResult> AutomaticCleanup(const PointCloud& cloud, const ObjectVolume* volume,
                                         const CleanupOptions& options,
                                         const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  const size_t n = cloud.points_.size();
  if (n < static_cast<size_t>(options.min_points)) {
    return Status(StatusCode::kFailedPrecondition,
                  "the cloud has " + std::to_string(n) + " points, fewer than the " + std::to_string(options.min_points) +
                      " cleanup needs; rerun `viewsphere dense` with more views or a larger image size");
  }
  auto report = [&](const CleanupStage& stage, size_t left) {
    if (progress) {
      progress(stage.name + ": removed " + std::to_string(stage.removed.size()) + " points, " + std::to_string(left) +
               " left" + (stage.detail.empty() ? "" : " (" + stage.detail + ")"));
    }
  };
  open3d::utility::random::Seed(static_cast<int>(options.seed & 0x7fffffff));
  CleanupResult result;
  std::vector<size_t> alive(n);
  std::iota(alive.begin(), alive.end(), size_t{0});

  if (options.crop_to_volume && volume != nullptr) {
    const auto start = Clock::now();
    CleanupStage stage;
    stage.name = "crop";
    Partition([&](size_t i) { return volume->Contains(cloud.points_[i], options.crop_margin); }, &alive, &stage);
    stage.seconds = SecondsSince(start);
    report(stage, alive.size());
    result.stages.push_back(std::move(stage));
  }

  if (options.remove_outliers && alive.size() > static_cast<size_t>(options.outlier_neighbors)) {
    const auto start = Clock::now();
    CleanupStage stage;
    stage.name = "outliers";
    const std::shared_ptr<PointCloud> subset = cloud.SelectByIndex(alive);
    const auto kept = std::get<1>(subset->RemoveStatisticalOutliers(options.outlier_neighbors, options.outlier_std_ratio));
    std::vector<char> keep(alive.size(), 0);
    for (size_t k : kept) keep[k] = 1;
    std::vector<size_t> next;
    for (size_t k = 0; k < alive.size(); ++k) (keep[k] ? next : stage.removed).push_back(alive[k]);
    alive = std::move(next);
    stage.seconds = SecondsSince(start);
    report(stage, alive.size());
    result.stages.push_back(std::move(stage));
  }

  // Spacing of what is left: the background is usually sparser than the object.
  {
    const std::shared_ptr<PointCloud> subset = cloud.SelectByIndex(alive);
    result.point_spacing = MedianPointSpacing(*subset);
  }
  const double spacing = result.point_spacing;

  if (options.remove_plane && spacing > 0.0) {
    const auto start = Clock::now();
    CleanupStage stage;
    stage.name = "plane";
    const double ransac_distance = options.plane_distance_spacings * spacing;
    const std::optional<SupportPlane> support =
        FindSupportPlane(cloud, alive, volume, ransac_distance, options, &stage.detail);
    if (support) {
      // Thickness from the residuals of the table points: dense noise is
      // often larger than the spacing, and a thin threshold would leave a crust.
      const Eigen::Vector4d* plane = &support->plane;
      const double thickness =
          std::clamp(options.plane_thickness_sigmas * support->sigma, ransac_distance, 4.0 * ransac_distance);
      const bool object_side_known = volume != nullptr;
      Partition(
          [&](size_t i) {
            const double r = PlaneDistance(*plane, cloud.points_[i]);
            return object_side_known ? r >= thickness : std::abs(r) >= thickness;
          },
          &alive, &stage);
      result.plane = *plane;
      std::ostringstream detail;
      detail.precision(3);
      detail << PlaneString(*plane) << ", thickness " << thickness << (object_side_known ? ", and below" : "");
      stage.detail = detail.str();
    }
    stage.seconds = SecondsSince(start);
    report(stage, alive.size());
    result.stages.push_back(std::move(stage));
  }

  if (options.keep_central_components && spacing > 0.0 && !alive.empty()) {
    const auto start = Clock::now();
    CleanupStage stage;
    stage.name = "components";
    const std::shared_ptr<PointCloud> subset = cloud.SelectByIndex(alive);
    const std::vector<int> labels =
        subset->ClusterDBSCAN(options.cluster_eps_spacings * spacing, static_cast<size_t>(options.cluster_min_points));
    std::map<int, size_t> size;
    std::map<int, size_t> inside;
    for (size_t k = 0; k < labels.size(); ++k) {
      if (labels[k] < 0) continue;
      ++size[labels[k]];
      if (volume != nullptr && volume->Contains(subset->points_[k])) ++inside[labels[k]];
    }
    int main_label = -1;
    size_t main_score = 0;
    for (const auto& [label, count] : size) {
      const size_t score = volume != nullptr ? inside[label] : count;
      if (score > main_score) main_label = label, main_score = score;
    }
    if (main_label < 0 && volume != nullptr) {
      // Nothing inside the box: fall back to the largest component.
      for (const auto& [label, count] : size) {
        if (count > main_score) main_label = label, main_score = count;
      }
    }
    std::vector<char> keep_label;
    int num_kept = 0;
    if (main_label >= 0) {
      keep_label.assign(size.rbegin()->first + 1, 0);
      const double main_size = static_cast<double>(size[main_label]);
      for (const auto& [label, count] : size) {
        const bool mostly_inside = volume != nullptr && 2 * inside[label] >= count;
        if (label == main_label || (mostly_inside && count >= options.cluster_min_fraction * main_size)) {
          keep_label[label] = 1;
          ++num_kept;
        }
      }
    }
    std::vector<size_t> next;
    for (size_t k = 0; k < alive.size(); ++k) {
      const bool keep = labels[k] >= 0 && keep_label[labels[k]] != 0;
      (keep ? next : stage.removed).push_back(alive[k]);
    }
    alive = std::move(next);
    stage.detail = std::to_string(size.size()) + " components, kept " + std::to_string(num_kept) + " (eps " +
                   std::to_string(options.cluster_eps_spacings * spacing) + ")";
    stage.seconds = SecondsSince(start);
    report(stage, alive.size());
    result.stages.push_back(std::move(stage));
  }

  for (CleanupStage& stage : result.stages) std::sort(stage.removed.begin(), stage.removed.end());
  result.kept = std::move(alive);
  std::sort(result.kept.begin(), result.kept.end());
  return result;
}

StatusOr<Eigen::Vector4d> SnapPlaneToCloud(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector4d& seed_plane,
                                           double band, double inlier_distance, const ObjectVolume* volume, int seed) {
  const Eigen::Vector4d unit = seed_plane / seed_plane.head<3>().norm();
  PointCloud candidates;
  for (const Eigen::Vector3d& x : points) {
    if (std::abs(PlaneDistance(unit, x)) > band) continue;
    if (volume != nullptr) {
      const Eigen::Vector3d local = volume->ToObject(x);
      if ((local.head<2>().array() >= volume->box_min.head<2>().array()).all() &&
          (local.head<2>().array() <= volume->box_max.head<2>().array()).all())
        continue;
    }
    candidates.points_.push_back(x);
  }
  if (candidates.points_.size() < 10)
    return Status(StatusCode::kFailedPrecondition, "only " + std::to_string(candidates.points_.size()) +
                                                       " points lie near the plane: pick three points on a surface");
  open3d::utility::random::Seed(seed);
  const auto [model, inliers] = candidates.SegmentPlane(inlier_distance, 3, 200);
  if (inliers.size() < 3) return Status(StatusCode::kFailedPrecondition, "no plane found near the picked points");
  Eigen::Vector4d plane = FitPlane(candidates, inliers);
  if (plane.head<3>().dot(unit.head<3>()) < 0.0) plane = -plane;
  return plane;
}

}  // namespace viewsphere
