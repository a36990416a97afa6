#include "recon/measure/measure.h"

#include "recon/cloud/ply.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <Eigen/SVD>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>

#include "capture/durable_file.h"
#include "capture/stats.h"
#include "recon/sfm/known_poses.h"

namespace viewsphere {
namespace fs = std::filesystem;
namespace {

constexpr double kPi = 3.14159265358979323846;

// Extent between the quantiles of the points projected on `axis`.
double Extent(const std::vector<Eigen::Vector2d>& xy, const Eigen::Vector2d& axis, double lo, double hi,
              std::vector<double>* scratch) {
  scratch->resize(xy.size());
  for (size_t i = 0; i < xy.size(); ++i) (*scratch)[i] = xy[i].dot(axis);
  const double high = QuantileInPlace(scratch, hi);
  return high - QuantileInPlace(scratch, lo);
}

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

// Points of a PLY cloud or mesh (vertices) as model coordinates, through the
// project's PLY readers (they refuse headers the file cannot hold).
StatusOr<std::vector<Eigen::Vector3d>> ReadPlyPoints(const std::string& path, bool mesh) {
  if (mesh) {
    StatusOr<open3d::geometry::TriangleMesh> m = ReadMeshPly(path);
    if (!m.ok()) return m.status();
    return std::move(m->vertices_);
  }
  StatusOr<open3d::geometry::PointCloud> cloud = ReadCloudPly(path);
  if (!cloud.ok()) return cloud.status();
  return std::move(cloud->points_);
}

nlohmann::json EstimateToJson(const ScaleEstimate& e) {
  return {{"source", e.source},
          {"scale_m_per_unit", e.m_per_unit},
          {"relative_uncertainty", e.relative_sigma},
          {"num_samples", e.num_samples},
          {"detail", e.detail}};
}

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

Status MeasureOptions::Check() const {
  VS_RETURN_IF_ERROR(exif.Check());
  if (marker) VS_RETURN_IF_ERROR(marker->Check());
  if (reference) VS_RETURN_IF_ERROR(reference->Check());
  if (!(poses_relative_sigma >= 0.0)) return Status(StatusCode::kInvalidArgument, "measure: poses_relative_sigma >= 0");
  if (!(low_quantile >= 0.0 && low_quantile < high_quantile && high_quantile <= 1.0))
    return Status(StatusCode::kInvalidArgument, "measure: need 0 <= low_quantile < high_quantile <= 1");
  if (box_margin < 0.0 || support_clearance < 0.0 || max_points < 100 || min_points < 3)
    return Status(StatusCode::kInvalidArgument,
                  "measure: box_margin >= 0, support_clearance >= 0, max_points >= 100, min_points >= 3");
  return Status::Ok();
}

std::optional<Eigen::Vector3d> MeasureResult::DimensionsMm() const {
  if (!scale) return std::nullopt;
  return Eigen::Vector3d(dimensions_units * scale->m_per_unit * 1000.0);
}

StatusOr<ObjectVolume> EstimateObjectVolumeFromCameras(const SparseModel& model, double radius_fraction) {
  if (model.images.size() < 3)
    return Status(StatusCode::kFailedPrecondition,
                  "the model has " + std::to_string(model.images.size()) +
                      " images; at least 3 are needed to place the object from the cameras");
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_center = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_up = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> centers;
  for (const auto& [id, image] : model.images) {
    const Eigen::Vector3d c = CameraCenter(image.cam_from_world);
    const Eigen::Vector3d d = ViewingDirection(image.cam_from_world);
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * c;
    centers.push_back(c);
    mean_center += c / static_cast<double>(model.images.size());
    mean_up += CameraUp(image.cam_from_world);
  }
  ObjectVolume volume;
  volume.source = "cameras";
  volume.center = A.ldlt().solve(b);
  Eigen::MatrixXd spread(centers.size(), 3);
  for (size_t i = 0; i < centers.size(); ++i) spread.row(i) = (centers[i] - mean_center).transpose();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(spread, Eigen::ComputeThinV);
  Eigen::Vector3d z = svd.matrixV().col(2);
  if (z.dot(mean_up) < 0) z = -z;
  const Eigen::Vector3d x = z.unitOrthogonal();
  volume.model_from_object.col(0) = x;
  volume.model_from_object.col(1) = z.cross(x);
  volume.model_from_object.col(2) = z;

  std::vector<double> distances;
  for (const Eigen::Vector3d& c : centers) distances.push_back((c - volume.center).norm());
  const double radius = radius_fraction * Median(std::move(distances));
  std::vector<double> coords[3];
  for (const auto& [id, point] : model.points3D) {
    if ((point.xyz - volume.center).norm() > radius) continue;
    const Eigen::Vector3d o = volume.ToObject(point.xyz);
    for (int k = 0; k < 3; ++k) coords[k].push_back(o[k]);
  }
  if (coords[0].size() < 10)
    return Status(StatusCode::kFailedPrecondition,
                  "only " + std::to_string(coords[0].size()) +
                      " model points lie near the point the cameras look at; no object to measure");
  for (int k = 0; k < 3; ++k) {
    volume.box_min[k] = QuantileInPlace(&coords[k], 0.01);
    volume.box_max[k] = QuantileInPlace(&coords[k], 0.99);
    if (!(volume.box_max[k] > volume.box_min[k])) volume.box_max[k] = volume.box_min[k] + 1e-9;
  }
  volume.radius = 0.5 * (volume.box_max - volume.box_min).norm();
  return volume;
}

Dimensions MeasureDimensions(const std::vector<Eigen::Vector3d>& points, double support_z,
                             const MeasureOptions& options) {
  Dimensions out;
  if (points.empty()) return out;
  const double lo = options.low_quantile, hi = options.high_quantile;
  std::vector<double> scratch;
  std::vector<Eigen::Vector2d> xy;
  xy.reserve(points.size());
  for (const Eigen::Vector3d& p : points) {
    scratch.push_back(p.z());
    xy.emplace_back(p.x(), p.y());
  }
  const double top = QuantileInPlace(&scratch, hi);
  out.size.z() = std::isfinite(support_z) ? top - support_z : top - QuantileInPlace(&scratch, lo);

  if (options.footprint == MeasureOptions::Footprint::kObjectAxes) {
    out.size.x() = Extent(xy, Eigen::Vector2d::UnitX(), lo, hi, &scratch);
    out.size.y() = Extent(xy, Eigen::Vector2d::UnitY(), lo, hi, &scratch);
    return out;
  }
  // Smallest-area rectangle of the robust extents: coarse search over a
  // quarter turn (a rectangle repeats every 90 degrees) on a subsample, then
  // a fine one around the best angle on all points.
  std::vector<Eigen::Vector2d> coarse;
  const size_t stride = std::max<size_t>(1, xy.size() / 5000);
  for (size_t i = 0; i < xy.size(); i += stride) coarse.push_back(xy[i]);
  auto area_at = [&](const std::vector<Eigen::Vector2d>& pts, double deg, double* w, double* d) {
    const double a = deg * kPi / 180.0;
    *w = Extent(pts, Eigen::Vector2d(std::cos(a), std::sin(a)), lo, hi, &scratch);
    *d = Extent(pts, Eigen::Vector2d(-std::sin(a), std::cos(a)), lo, hi, &scratch);
    return *w * *d;
  };
  double best_deg = 0.0, best_area = 1e300, w = 0.0, d = 0.0;
  for (double deg = 0.0; deg < 90.0; deg += 1.0) {
    const double area = area_at(coarse, deg, &w, &d);
    if (area < best_area) {
      best_area = area;
      best_deg = deg;
    }
  }
  const double center_deg = best_deg;
  best_area = 1e300;
  for (double deg = center_deg - 1.0; deg <= center_deg + 1.0 + 1e-9; deg += 0.1) {
    const double area = area_at(xy, deg, &w, &d);
    if (area < best_area) {
      best_area = area;
      best_deg = deg;
      out.size.x() = w;
      out.size.y() = d;
    }
  }
  // Width is the longer side; the angle is that side's direction from x, in [0, 180).
  if (out.size.y() > out.size.x()) {
    std::swap(out.size.x(), out.size.y());
    best_deg += 90.0;
  }
  out.footprint_angle_deg = std::fmod(best_deg + 360.0, 180.0);
  return out;
}

StatusOr<MeasureResult> MeasureSession(const std::string& session_dir, const MeasureOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  auto progress = [&](const std::string& line) {
    if (options.on_progress) options.on_progress(line);
  };
  StatusOr<SessionModel> session = LoadSessionModel(session_dir, SessionModelNeeds{2, true, "measure"});
  if (!session.ok()) return session.status();
  MeasureResult result;
  result.session_dir = session_dir;

  // Scale sources. Known poses with a unit come first: they are the scale.
  StatusOr<std::optional<SessionPosesInfo>> poses = ReadSessionPosesInfo(session_dir);
  if (!poses.ok()) return poses.status();
  std::optional<ScaleEstimate> from_poses;
  if (*poses && (*poses)->MetresPerUnit()) {
    from_poses = ScaleEstimate{"poses", *(*poses)->MetresPerUnit(), options.poses_relative_sigma, (*poses)->num_images,
                               "known camera poses in " + (*poses)->dir + " (1 unit = 1 " + (*poses)->unit + ")"};
    result.estimates.push_back(*from_poses);
    progress("scale: known camera poses, 1 unit = 1 " + (*poses)->unit);
  } else if (*poses) {
    result.notes.push_back("poses: the cameras are known (" + (*poses)->dir +
                           ") but not their unit; replay with --poses-unit m|mm for a metric scale from them");
  }
  if (options.use_exif) {
    progress("scale: EXIF SubjectDistance (seed 002 eq. 1)");
    StatusOr<ScaleEstimate> exif = EstimateScaleFromExif(*session, options.exif, &result.exif_shots);
    if (exif.ok())
      result.estimates.push_back(*exif);
    else
      result.notes.push_back("exif: " + exif.status().message());
  }
  if (options.marker) {
    progress("scale: ArUco markers of " + Fixed(options.marker->marker_side_mm, 2) + " mm");
    MarkerScaleOptions marker = *options.marker;
    if (!marker.on_progress) marker.on_progress = options.on_progress;
    StatusOr<ScaleEstimate> m = EstimateScaleFromMarkers(*session, marker, &result.markers);
    if (m.ok())
      result.estimates.push_back(*m);
    else if (m.status().code() == StatusCode::kNotFound)
      result.notes.push_back("marker: " + m.status().message());
    else
      return m.status();
  }
  if (options.reference) {
    StatusOr<ScaleEstimate> r = EstimateScaleFromReference(session->model, *options.reference);
    if (!r.ok()) return r.status();
    result.estimates.push_back(*r);
  }
  if (!result.estimates.empty()) {
    result.scale = from_poses ? *from_poses : *CombineScaleEstimates(result.estimates);
    // Sources that disagree beyond their uncertainties deserve a look.
    for (const ScaleEstimate& e : result.estimates) {
      const double sigma = std::hypot(e.relative_sigma, result.scale->relative_sigma);
      const double off = std::abs(std::log(e.m_per_unit / result.scale->m_per_unit));
      if (result.estimates.size() > 1 && off > 3.0 * sigma)
        result.notes.push_back(e.source + " disagrees with the combined scale by " + Fixed(100.0 * off, 1) +
                               " % (more than 3 sigma); check its input");
    }
    progress("scale: " + Fixed(result.scale->m_per_unit * 1000.0, 4) + " mm per unit from " + result.scale->source +
             " (+-" + Fixed(100.0 * result.scale->relative_sigma, 2) + " %)");
  } else {
    result.notes.push_back(
        "no scale source: dimensions are in model units. Give one with --marker-mm SIDE (ArUco markers in the "
        "shots), --reference-mm D --between A B (a known distance between two points or camera centres), or "
        "shoot with a camera that records EXIF SubjectDistance");
    if (options.require_scale)
      return Status(StatusCode::kFailedPrecondition,
                    session_dir + ": no scale source (" +
                        (result.notes.size() > 1 ? result.notes.front() : std::string("none given")) +
                        "); give --marker-mm SIDE or --reference-mm D --between A B");
  }

  // Object frame.
  if (session->volume) {
    result.volume = *session->volume;
    result.volume_source = "object.json (" + session->volume->source + ")";
  } else {
    StatusOr<ObjectVolume> volume = EstimateObjectVolumeFromCameras(session->model);
    if (!volume.ok()) return volume.status();
    result.volume = *volume;
    result.volume_source = "cameras (no object.json: centre where the optical axes meet, up from the camera ring)";
    result.notes.push_back("no " + session->model_dir + "/object.json: the object frame was estimated from the cameras");
  }
  // The table height, when the frame does not know it: the plane the cleanup removed.
  if (!std::isfinite(result.volume.support_z)) {
    const std::string plane_path = (fs::path(session_dir) / "dense" / "support_plane.json").string();
    StatusOr<Eigen::Vector4d> plane = ReadSupportPlane(plane_path);
    if (plane.ok()) {
      result.volume.support_z = SupportZFromPlane(result.volume, *plane);
      result.notes.push_back("support height from " + plane_path);
    } else if (plane.status().code() != StatusCode::kNotFound) {
      result.notes.push_back(plane.status().message() + "; the height is measured from the lowest object points");
    }
  }

  // Point set: the best one that exists. The visual hull (its mesh's
  // vertices) comes right after the cleaned cloud: where there is no cleaned
  // cloud the object may be one stereo cannot see.
  const fs::path dir(session_dir);
  std::vector<Eigen::Vector3d> raw;
  std::error_code ec;
  for (const auto& [rel, is_mesh] : std::vector<std::pair<std::string, bool>>{{"dense/cleaned.ply", false},
                                                                              {"hull/hull.ply", true},
                                                                              {"dense/filled.ply", false},
                                                                              {"dense/fused.ply", false},
                                                                              {"mesh/mesh.ply", true}}) {
    if (!fs::is_regular_file(dir / rel, ec)) continue;
    StatusOr<std::vector<Eigen::Vector3d>> read = ReadPlyPoints((dir / rel).string(), is_mesh);
    if (!read.ok() || read->empty()) {
      result.notes.push_back(rel + (read.ok() ? " has no points" : " is unreadable (" + read.status().message() + ")") +
                             "; skipped");
      continue;
    }
    raw = std::move(*read);
    result.points_source = rel;
    break;
  }
  if (result.points_source.empty()) {
    result.points_source = "sparse";
    for (const auto& [id, point] : session->model.points3D) raw.push_back(point.xyz);
  }
  const ObjectVolume& volume = result.volume;
  const Eigen::Vector3d box_size = volume.box_max - volume.box_min;
  const Eigen::Vector3d grow = options.box_margin * box_size;
  const double support = volume.support_z;
  const double floor_z = std::isfinite(support) ? support + options.support_clearance * box_size.z() : -1e300;
  std::vector<Eigen::Vector3d> object_points;
  const size_t stride = std::max<size_t>(1, raw.size() / static_cast<size_t>(options.max_points));
  for (size_t i = 0; i < raw.size(); i += stride) {
    const Eigen::Vector3d o = volume.ToObject(raw[i]);
    if ((o.array() < (volume.box_min - grow).array()).any() || (o.array() > (volume.box_max + grow).array()).any())
      continue;
    if (o.z() < floor_z) continue;
    object_points.push_back(o);
  }
  result.num_points = static_cast<int>(object_points.size());
  progress("points: " + std::to_string(object_points.size()) + " of " + std::to_string(raw.size()) + " from " +
           result.points_source + " inside the object volume");
  if (result.num_points < options.min_points)
    return Status(StatusCode::kFailedPrecondition,
                  session_dir + ": only " + std::to_string(result.num_points) + " points of " +
                      result.points_source + " lie inside the object volume (at least " +
                      std::to_string(options.min_points) +
                      " needed); run `viewsphere dense` or capture more shots around the object");
  const Dimensions dims = MeasureDimensions(object_points, support, options);
  result.dimensions_units = dims.size;
  result.footprint_angle_deg = dims.footprint_angle_deg;

  if (options.points) {
    StatusOr<Eigen::Vector3d> a = ResolveModelPoint(session->model, options.points->first);
    if (!a.ok()) return a.status();
    StatusOr<Eigen::Vector3d> b = ResolveModelPoint(session->model, options.points->second);
    if (!b.ok()) return b.status();
    result.distance_units = (*a - *b).norm();
    result.distance_points = *options.points;
  }
  return result;
}

nlohmann::json MeasureResultToJson(const MeasureResult& r) {
  nlohmann::json j;
  const std::optional<Eigen::Vector3d> mm = r.DimensionsMm();
  if (r.scale) {
    j["scale_m_per_unit"] = r.scale->m_per_unit;
    j["scale_source"] = r.scale->source;
    j["relative_uncertainty"] = r.scale->relative_sigma;
    j["dimensions_mm"] = {{"height", mm->z()}, {"width", mm->x()}, {"depth", mm->y()}};
    j["dimensions_uncertainty_mm"] = {{"height", mm->z() * r.scale->relative_sigma},
                                      {"width", mm->x() * r.scale->relative_sigma},
                                      {"depth", mm->y() * r.scale->relative_sigma}};
  } else {
    j["scale_m_per_unit"] = nullptr;
    j["scale_source"] = "none";
    j["relative_uncertainty"] = nullptr;
    j["dimensions_mm"] = {{"height", nullptr}, {"width", nullptr}, {"depth", nullptr}};
  }
  j["dimensions_units"] = {
      {"height", r.dimensions_units.z()}, {"width", r.dimensions_units.x()}, {"depth", r.dimensions_units.y()}};
  j["footprint_angle_deg"] = r.footprint_angle_deg;
  j["points_source"] = r.points_source;
  j["num_points"] = r.num_points;
  j["volume_source"] = r.volume_source;
  j["estimates"] = nlohmann::json::array();
  for (const ScaleEstimate& e : r.estimates) j["estimates"].push_back(EstimateToJson(e));
  if (!r.exif_shots.empty()) {
    j["exif_shots"] = nlohmann::json::array();
    for (const ExifShotScale& s : r.exif_shots)
      j["exif_shots"].push_back({{"image", s.image_name},
                                 {"focal_length_mm", s.input.focal_length_mm},
                                 {"sensor_px_per_mm", s.input.sensor_px_per_mm},
                                 {"subject_distance_m", s.input.subject_distance_m},
                                 {"model_focal_px", s.input.model_focal_px},
                                 {"subject_depth_units", s.input.subject_depth_units},
                                 {"scale_m_per_unit", s.m_per_unit},
                                 {"inlier", s.inlier}});
  }
  if (!r.markers.empty()) {
    j["markers"] = nlohmann::json::array();
    for (const MarkerSighting& m : r.markers) {
      nlohmann::json corners = nlohmann::json::array();
      for (const Eigen::Vector3d& c : m.corners) corners.push_back(Vec(c));
      j["markers"].push_back({{"id", m.marker_id},
                              {"views", m.num_views},
                              {"side_units", m.mean_side_units},
                              {"side_spread", m.side_spread},
                              {"rms_reprojection_px", m.rms_reprojection_px},
                              {"corners", corners}});
    }
  }
  if (r.distance_units) {
    j["distance"] = {{"a", r.distance_points.first}, {"b", r.distance_points.second}, {"units", *r.distance_units}};
    if (r.scale) {
      j["distance_mm"] = *r.distance_units * r.scale->m_per_unit * 1000.0;
      j["distance"]["mm"] = j["distance_mm"];
    } else {
      j["distance_mm"] = nullptr;
    }
  }
  j["object_frame"] = {{"center", Vec(r.volume.center)},
                       {"z_axis", Vec(r.volume.model_from_object.col(2))},
                       {"support_z", std::isfinite(r.volume.support_z) ? nlohmann::json(r.volume.support_z)
                                                                        : nlohmann::json(nullptr)}};
  j["notes"] = r.notes;
  return j;
}

Status WriteMeasureJson(const std::string& session_dir, const MeasureResult& result) {
  const fs::path path = fs::path(session_dir) / "measure.json";
  return WriteFileDurably(path.string(), std::string_view(MeasureResultToJson(result).dump(2) + "\n"));
}

StatusOr<std::optional<ScaleEstimate>> ReadMeasuredScale(const std::string& session_dir) {
  const fs::path path = fs::path(session_dir) / "measure.json";
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::optional<ScaleEstimate>();
  std::ifstream in(path);
  try {
    nlohmann::json j;
    in >> j;
    if (!j.contains("scale_m_per_unit") || j["scale_m_per_unit"].is_null()) return std::optional<ScaleEstimate>();
    ScaleEstimate e;
    e.m_per_unit = j.at("scale_m_per_unit").get<double>();
    e.source = j.value("scale_source", std::string("measure.json"));
    if (j.contains("relative_uncertainty") && j["relative_uncertainty"].is_number())
      e.relative_sigma = j["relative_uncertainty"].get<double>();
    if (!(e.m_per_unit > 0.0) || !std::isfinite(e.m_per_unit))
      return Status(StatusCode::kCorrupt, path.string() + ": scale_m_per_unit must be a positive number");
    return std::optional<ScaleEstimate>(e);
  } catch (const std::exception& e) {
    return Status(StatusCode::kCorrupt,
                  path.string() + ": " + e.what() + "; run `viewsphere measure` again to rewrite it");
  }
}

}  // namespace viewsphere
