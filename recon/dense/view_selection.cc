#include "recon/dense/view_selection.h"

#include <algorithm>
#include <cmath>

namespace viewsphere {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

double AngleWeight(double theta_deg, const ViewSelectionOptions& options) {
  if (theta_deg < options.min_angle_deg) return 0.0;
  const double sigma = theta_deg < options.theta0_deg ? options.sigma_below_deg : options.sigma_above_deg;
  const double d = (theta_deg - options.theta0_deg) / sigma;
  return std::exp(-0.5 * d * d);
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = a.normalized().dot(b.normalized());
  return std::acos(std::clamp(c, -1.0, 1.0)) / kDegToRad;
}

}  // namespace

Status ViewSelectionOptions::Check() const {
  if (num_neighbors < 1 || num_neighbors > 32)
    return Status(StatusCode::kInvalidArgument, "dense: --num-neighbors must be in [1, 32]");
  if (!(theta0_deg > 0.0) || !(sigma_below_deg > 0.0) || !(sigma_above_deg > 0.0) || min_angle_deg < 0.0 ||
      min_shared_points < 1)
    return Status(StatusCode::kInvalidArgument,
                  "dense view selection: angles and widths must be positive, min_shared_points >= 1");
  return Status::Ok();
}

std::map<image_id_t, std::vector<image_id_t>> SelectSourceViews(const SparseModel& model,
                                                                const ViewSelectionOptions& options,
                                                                const std::optional<Eigen::Vector3d>& fallback_center) {
  std::map<image_id_t, Eigen::Vector3d> centers;
  for (const auto& [id, image] : model.images) centers[id] = CameraCenter(image.cam_from_world);

  // scores[i][j], accumulated over the points both observe.
  std::map<image_id_t, std::map<image_id_t, double>> scores;
  std::map<image_id_t, std::map<image_id_t, int>> shared;
  if (!model.points3D.empty()) {
    std::vector<image_id_t> ids;
    for (const auto& [pid, point] : model.points3D) {
      ids.clear();
      for (const TrackElement& el : point.track)
        if (model.images.count(el.image_id)) ids.push_back(el.image_id);
      std::sort(ids.begin(), ids.end());
      ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
      for (size_t a = 0; a < ids.size(); ++a)
        for (size_t b = a + 1; b < ids.size(); ++b) {
          const double theta = AngleDeg(centers[ids[a]] - point.xyz, centers[ids[b]] - point.xyz);
          const double w = AngleWeight(theta, options);
          scores[ids[a]][ids[b]] += w;
          scores[ids[b]][ids[a]] += w;
          ++shared[ids[a]][ids[b]];
          ++shared[ids[b]][ids[a]];
        }
    }
  } else {
    for (const auto& [i, image_i] : model.images)
      for (const auto& [j, image_j] : model.images) {
        if (i == j) continue;
        double theta = 0.0;
        if (fallback_center) {
          const Eigen::Vector3d to_i = *fallback_center - centers[i], to_j = *fallback_center - centers[j];
          // Both must look towards the object (it lies in front of both cameras).
          if (to_i.dot(ViewingDirection(image_i.cam_from_world)) <= 0.0 ||
              to_j.dot(ViewingDirection(image_j.cam_from_world)) <= 0.0)
            continue;
          theta = AngleDeg(-to_i, -to_j);
        } else {
          theta = AngleDeg(ViewingDirection(image_i.cam_from_world), ViewingDirection(image_j.cam_from_world));
        }
        scores[i][j] = AngleWeight(theta, options);
        shared[i][j] = options.min_shared_points;
      }
  }

  std::map<image_id_t, std::vector<image_id_t>> out;
  for (const auto& [i, image] : model.images) {
    std::vector<std::pair<double, image_id_t>> ranked;
    for (const auto& [j, score] : scores[i])
      if (score > 0.0 && shared[i][j] >= options.min_shared_points) ranked.push_back({score, j});
    // Best score first; ties by id so the choice is deterministic.
    std::sort(ranked.begin(), ranked.end(),
              [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    std::vector<image_id_t>& list = out[i];
    for (size_t k = 0; k < ranked.size() && static_cast<int>(k) < options.num_neighbors; ++k)
      list.push_back(ranked[k].second);
  }
  return out;
}

}  // namespace viewsphere
