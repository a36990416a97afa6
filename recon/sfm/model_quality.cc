#include "recon/sfm/model_quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "capture/stats.h"
#include "recon/sfm/bundle.h"
#include "recon/sfm/camera.h"

namespace viewsphere {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
// Rays compared per point at most (tracks longer than this are subsampled evenly).
constexpr size_t kMaxRaysPerPoint = 12;

std::string Format(const char* format, double a, double b = 0.0, double c = 0.0) {
  char text[256];
  std::snprintf(text, sizeof(text), format, a, b, c);
  return text;
}

}  // namespace

std::string IntrinsicsReport::Describe() const {
  std::string line = current.model + " f " + Format("%.1f px", SfmMeanFocal(current));
  const std::string source = prior.source.empty() ? std::string("given") : prior.source;
  if (fixed) {
    line += " (" + source + ", kept fixed)";
  } else if (refined) {
    line += " (" + source + " prior " + Format("%.1f px, %+.1f %%)", SfmMeanFocal(prior), 100.0 * focal_change);
  } else {
    line += " (" + source + " prior, not refined: too few or too similar views)";
  }
  if (current.model == "SIMPLE_RADIAL" && current.params.size() == 4) line += Format(", k %.4f", current.params[3]);
  if (current.model == "RADIAL" && current.params.size() == 5)
    line += Format(", k1 %.4f, k2 %.4f", current.params[3], current.params[4]);
  if (!fixed) line += ", principal point fixed at the centre";
  return line;
}

IntrinsicsReport MakeIntrinsicsReport(const CameraIntrinsics& prior, const CameraIntrinsics& current, bool fixed,
                                      bool refined) {
  IntrinsicsReport report;
  report.prior = prior;
  report.current = current;
  report.fixed = fixed;
  report.refined = refined && !fixed;
  const double prior_focal = SfmMeanFocal(prior);
  if (report.refined && prior_focal > 0.0) report.focal_change = SfmMeanFocal(current) / prior_focal - 1.0;
  return report;
}

Status ModelQualityOptions::Check() const {
  if (!(small_angle_deg > 0.0)) return Status(StatusCode::kInvalidArgument, "model quality: small_angle_deg must be > 0");
  if (!(min_median_angle_deg >= 0.0))
    return Status(StatusCode::kInvalidArgument, "model quality: min_median_angle_deg must be >= 0");
  if (!(max_small_angle_fraction >= 0.0 && max_small_angle_fraction <= 1.0))
    return Status(StatusCode::kInvalidArgument, "model quality: max_small_angle_fraction must be in [0, 1]");
  if (!(min_mean_track_length >= 0.0))
    return Status(StatusCode::kInvalidArgument, "model quality: min_mean_track_length must be >= 0");
  if (!(max_exif_focal_change > 0.0))
    return Status(StatusCode::kInvalidArgument, "model quality: max_exif_focal_change must be > 0");
  return Status::Ok();
}

std::string ModelQuality::Describe() const {
  std::string line = "quality: " + std::to_string(num_points) + " points in " + std::to_string(num_images) +
                     " shots, track " + Format("%.1f views", mean_track_length) + ", triangulation angle median " +
                     Format("%.1f deg (%.0f %% below %.1f deg)", median_tri_angle_deg, 100.0 * small_angle_fraction,
                            small_angle_deg) +
                     Format(", rms %.2f px", rms_reprojection_px);
  if (!suspicious) return line + ": ok";
  line += ": SUSPICIOUS, the model may be wrong although its reprojection error is low";
  for (const std::string& warning : warnings) line += "\n  - " + warning;
  return line;
}

ModelQuality AssessModel(const SparseModel& model, const IntrinsicsReport& intrinsics,
                         const ModelQualityOptions& options) {
  VS_CHECK_MSG(options.Check().ok(), options.Check().message());
  ModelQuality quality;
  quality.intrinsics = intrinsics;
  quality.small_angle_deg = options.small_angle_deg;
  quality.num_images = static_cast<int>(model.images.size());
  quality.num_points = static_cast<int>(model.points3D.size());
  std::map<image_id_t, Eigen::Vector3d> centers;
  for (const auto& [id, image] : model.images) centers[id] = CameraCenter(image.cam_from_world);

  std::vector<double> angles;
  angles.reserve(model.points3D.size());
  size_t observations = 0;
  double squared_error = 0.0;
  size_t finite_errors = 0;
  int small = 0;
  std::vector<Eigen::Vector3d> rays;
  for (const auto& [id, point] : model.points3D) {
    observations += point.track.size();
    rays.clear();
    const size_t stride = std::max<size_t>(1, (point.track.size() + kMaxRaysPerPoint - 1) / kMaxRaysPerPoint);
    for (size_t k = 0; k < point.track.size(); ++k) {
      const TrackElement& element = point.track[k];
      auto image = model.images.find(element.image_id);
      if (image == model.images.end()) continue;
      const double error = ReprojectionErrorPx(model.cameras.at(image->second.camera_id), image->second, point.xyz,
                                               image->second.points2D.at(element.point2D_idx).xy);
      if (std::isfinite(error)) {
        squared_error += error * error;
        ++finite_errors;
      }
      if (k % stride == 0) rays.push_back((point.xyz - centers.at(element.image_id)).normalized());
    }
    double largest = 0.0;
    for (size_t a = 0; a < rays.size(); ++a)
      for (size_t b = a + 1; b < rays.size(); ++b)
        largest = std::max(largest, std::atan2(rays[a].cross(rays[b]).norm(), rays[a].dot(rays[b])) / kDeg);
    angles.push_back(largest);
    if (largest < options.small_angle_deg) ++small;
  }
  if (!model.points3D.empty()) {
    quality.mean_track_length = static_cast<double>(observations) / static_cast<double>(model.points3D.size());
    quality.median_tri_angle_deg = Median(angles);
    quality.small_angle_fraction = static_cast<double>(small) / static_cast<double>(model.points3D.size());
  }
  if (finite_errors > 0) quality.rms_reprojection_px = std::sqrt(squared_error / static_cast<double>(finite_errors));

  if (quality.num_images < 2 || quality.num_points == 0) {
    quality.warnings.push_back("the model has " + std::to_string(quality.num_images) + " shots and " +
                               std::to_string(quality.num_points) + " points; there is nothing to trust yet");
  } else {
    if (quality.median_tri_angle_deg < options.min_median_angle_deg)
      quality.warnings.push_back(
          Format("median triangulation angle %.2f deg is below %.1f deg: the shots are too close together for the "
                 "depth to be measured; step further around the object between shots",
                 quality.median_tri_angle_deg, options.min_median_angle_deg));
    if (quality.small_angle_fraction > options.max_small_angle_fraction)
      quality.warnings.push_back(Format("%.0f %% of the points are seen under less than %.1f deg (at most %.0f %% "
                                        "expected): their depth, and the poses resting on them, are weak",
                                        100.0 * quality.small_angle_fraction, options.small_angle_deg,
                                        100.0 * options.max_small_angle_fraction));
    if (quality.mean_track_length < options.min_mean_track_length)
      quality.warnings.push_back(Format("mean track length %.2f views is below %.1f: most points are seen by two "
                                        "shots only, so nothing checks them; take more overlapping shots",
                                        quality.mean_track_length, options.min_mean_track_length));
  }
  if (intrinsics.refined && intrinsics.prior.source.rfind("exif", 0) == 0 &&
      std::abs(intrinsics.focal_change) > options.max_exif_focal_change)
    quality.warnings.push_back(Format("the self-calibrated focal moved %+.0f %% from its EXIF prior (more than %.0f %%): "
                                      "focal and depth may have traded off; give the intrinsics with --camera-params "
                                      "or calibrate",
                                      100.0 * intrinsics.focal_change, 100.0 * options.max_exif_focal_change));
  quality.suspicious = !quality.warnings.empty();
  return quality;
}

}  // namespace viewsphere
