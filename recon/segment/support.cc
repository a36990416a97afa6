#include "recon/segment/support.h"

#include <cmath>
#include <filesystem>
#include <vector>

#include "recon/segment/auto_segment.h"

namespace viewsphere {
namespace {

// The plane z = support_z of the object frame, normal up.
Eigen::Vector4d LevelPlane(const ObjectVolume& volume, double support_z) {
  const Eigen::Vector3d n = volume.model_from_object.col(2);
  const Eigen::Vector3d on_plane = volume.center + support_z * n;
  return Eigen::Vector4d(n.x(), n.y(), n.z(), -n.dot(on_plane));
}

}  // namespace

std::optional<SupportPlane> ResolveSupportPlane(const std::string& session_dir, const ObjectVolume& volume,
                                                const SparseModel& model) {
  if (std::isfinite(volume.support_z)) return SupportPlane{LevelPlane(volume, volume.support_z), "object.json"};
  StatusOr<Eigen::Vector4d> plane =
      ReadSupportPlane((std::filesystem::path(session_dir) / "dense" / "support_plane.json").string());
  if (plane.ok()) return SupportPlane{*plane, "clean"};
  std::vector<Eigen::Vector3d> points;
  points.reserve(model.points3D.size());
  for (const auto& [id, point] : model.points3D) points.push_back(point.xyz);
  if (std::optional<Eigen::Vector4d> fitted = FitSupportPlane(points, volume, AutoSegmentOptions().search_margin))
    return SupportPlane{*fitted, "sparse points"};
  if (std::optional<double> z = EstimateSupportHeight(points, volume))
    return SupportPlane{LevelPlane(volume, *z), "sparse points, level"};
  return std::nullopt;
}

}  // namespace viewsphere
