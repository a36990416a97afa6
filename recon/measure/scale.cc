#include "recon/measure/scale.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/intrinsics.h"
#include "capture/stats.h"

namespace viewsphere {
namespace {

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

// Focal length in pixels of a model camera (mean of fx and fy).
double FocalPx(const CameraIntrinsics& intrinsics) { return 0.5 * (intrinsics.fx() + intrinsics.fy()); }

// Median depth of the image's triangulated observations in the central window.
std::optional<double> CentralPointsDepth(const SparseModel& model, const ModelImage& image,
                                         const CameraIntrinsics& intrinsics, const ExifScaleOptions& options) {
  const double half_w = 0.5 * options.central_fraction * intrinsics.width;
  const double half_h = 0.5 * options.central_fraction * intrinsics.height;
  std::vector<double> depths;
  for (const ModelPoint2D& p : image.points2D) {
    if (p.point3D_id == kInvalidPoint3DId) continue;
    if (std::abs(p.xy.x() - intrinsics.cx()) > half_w || std::abs(p.xy.y() - intrinsics.cy()) > half_h) continue;
    auto it = model.points3D.find(p.point3D_id);
    if (it == model.points3D.end()) continue;
    const double z = (image.cam_from_world * it->second.xyz).z();
    if (z > 0) depths.push_back(z);
  }
  if (static_cast<int>(depths.size()) < options.min_central_points) return std::nullopt;
  return Median(std::move(depths));
}

// Linear (DLT) triangulation from normalized image coordinates.
std::optional<Eigen::Vector3d> TriangulateNormalized(const std::vector<Eigen::Matrix<double, 3, 4>>& poses,
                                                     const std::vector<Eigen::Vector2d>& xs) {
  if (poses.size() < 2) return std::nullopt;
  Eigen::MatrixXd A(2 * poses.size(), 4);
  for (size_t i = 0; i < poses.size(); ++i) {
    A.row(2 * i) = xs[i].x() * poses[i].row(2) - poses[i].row(0);
    A.row(2 * i + 1) = xs[i].y() * poses[i].row(2) - poses[i].row(1);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (std::abs(X.w()) < 1e-12) return std::nullopt;
  return Eigen::Vector3d(X.head<3>() / X.w());
}

// Bilinear intensity of an 8-bit image at (x, y) (OpenCV pixel-centre coordinates); -1 outside.
double Bilinear(const cv::Mat& gray, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= gray.cols || y0 + 1 >= gray.rows) return -1.0;
  const double fx = x - x0, fy = y - y0;
  const double a = gray.at<uint8_t>(y0, x0), b = gray.at<uint8_t>(y0, x0 + 1);
  const double c = gray.at<uint8_t>(y0 + 1, x0), d = gray.at<uint8_t>(y0 + 1, x0 + 1);
  return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * d);
}

// Corners where the marker's four outer edges meet: each side's black-to-white
// transition is located at the 50 % level along its normal (sub-pixel, unbiased
// for a symmetric blur, unlike corner-based refinement, which settles inside an
// L-shaped corner), a line is fitted per side and adjacent lines are intersected.
// Returns false (corners unchanged) when a side has too few clean samples.
bool RefineCornersByEdges(const cv::Mat& gray, std::vector<cv::Point2f>* corners) {
  std::array<Eigen::Vector2d, 4> c;
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  for (int k = 0; k < 4; ++k) {
    c[k] = Eigen::Vector2d((*corners)[k].x, (*corners)[k].y);
    center += c[k] / 4.0;
  }
  std::array<Eigen::Vector2d, 4> line_point, line_dir;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d p0 = c[k], p1 = c[(k + 1) % 4];
    const double length = (p1 - p0).norm();
    if (length < 8.0) return false;
    const Eigen::Vector2d dir = (p1 - p0) / length;
    Eigen::Vector2d normal(-dir.y(), dir.x());
    if (normal.dot(0.5 * (p0 + p1) - center) < 0) normal = -normal;  // outwards, into the white quiet zone
    // Stay within the black border module inside and the quiet zone outside (a side is 6 modules).
    const double reach = std::clamp(0.08 * length, 1.5, 8.0);
    std::vector<Eigen::Vector2d> edge;
    const int samples = std::max(8, static_cast<int>(0.6 * length));
    for (int i = 0; i < samples; ++i) {
      const Eigen::Vector2d q = p0 + (0.2 + 0.6 * i / (samples - 1)) * (p1 - p0);
      std::vector<double> profile;
      for (double s = -reach; s <= reach + 1e-9; s += 0.25) profile.push_back(Bilinear(gray, q.x() + s * normal.x(), q.y() + s * normal.y()));
      if (*std::min_element(profile.begin(), profile.end()) < 0) continue;
      const double lo = *std::min_element(profile.begin(), profile.end());
      const double hi = *std::max_element(profile.begin(), profile.end());
      if (hi - lo < 40.0) continue;
      const double level = 0.5 * (lo + hi);
      // The last dark-to-bright crossing going outwards from the inside.
      std::optional<double> crossing;
      for (size_t j = 0; j + 1 < profile.size(); ++j)
        if (profile[j] < level && profile[j + 1] >= level)
          crossing = -reach + 0.25 * (j + (level - profile[j]) / (profile[j + 1] - profile[j]));
      if (crossing) edge.push_back(q + *crossing * normal);
    }
    if (edge.size() < 5) return false;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& e : edge) mean += e / static_cast<double>(edge.size());
    Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
    for (const Eigen::Vector2d& e : edge) scatter += (e - mean) * (e - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
    line_point[k] = mean;
    line_dir[k] = eig.eigenvectors().col(1);
  }
  std::vector<cv::Point2f> refined(4);
  for (int k = 0; k < 4; ++k) {
    // Corner k joins side k-1 (c[k-1] -> c[k]) and side k (c[k] -> c[k+1]).
    const int prev = (k + 3) % 4;
    Eigen::Matrix2d A;
    A.col(0) = line_dir[prev];
    A.col(1) = -line_dir[k];
    if (std::abs(A.determinant()) < 1e-6) return false;
    const Eigen::Vector2d ts = A.inverse() * (line_point[k] - line_point[prev]);
    const Eigen::Vector2d x = line_point[prev] + ts.x() * line_dir[prev];
    if ((x - c[k]).norm() > 3.0) return false;  // not the corner the detector found
    refined[k] = cv::Point2f(static_cast<float>(x.x()), static_cast<float>(x.y()));
  }
  *corners = refined;
  return true;
}

StatusOr<cv::Ptr<cv::aruco::Dictionary>> DictionaryByName(const std::string& name) {
  static const std::map<std::string, cv::aruco::PREDEFINED_DICTIONARY_NAME> kNames = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},       {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},     {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},       {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},     {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},       {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},     {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},       {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
  };
  auto it = kNames.find(name);
  if (it == kNames.end())
    return Status(StatusCode::kInvalidArgument,
                  "unknown ArUco dictionary '" + name + "'; use e.g. DICT_4X4_50, DICT_5X5_100, DICT_6X6_250");
  return cv::aruco::getPredefinedDictionary(it->second);
}

}  // namespace

std::optional<double> ExifScaleMetresPerUnit(const ExifScaleInput& in) {
  if (!(in.focal_length_mm > 0) || !(in.sensor_px_per_mm > 0) || !(in.model_focal_px > 0) ||
      !(in.subject_depth_units > 0))
    return std::nullopt;
  const double distance_mm = 1000.0 * in.subject_distance_m;
  if (!(distance_mm > in.focal_length_mm)) return std::nullopt;
  const double magnification = in.focal_length_mm / (distance_mm - in.focal_length_mm);
  // Model units per real millimetre (eq. 1 with Real = 1 mm).
  const double units_per_mm = magnification * in.sensor_px_per_mm * in.subject_depth_units / in.model_focal_px;
  return 1.0 / (1000.0 * units_per_mm);
}

std::optional<double> SensorPixelsPerMm(const ExifInfo& exif, int image_width, int image_height) {
  if (image_width <= 0) return std::nullopt;
  if (exif.focal_plane_x_resolution && *exif.focal_plane_x_resolution > 0) {
    if (std::optional<double> unit_mm = exif.FocalPlaneUnitMm()) {
      const double px_per_mm = *exif.focal_plane_x_resolution / *unit_mm;
      // The resolution refers to the image as captured (PixelXDimension wide).
      const double captured_width =
          exif.pixel_x_dimension && *exif.pixel_x_dimension > 0 ? *exif.pixel_x_dimension : image_width;
      return px_per_mm * image_width / captured_width;
    }
  }
  if (exif.make && exif.model) {
    if (std::optional<double> sensor_mm = SensorWidthMm(*exif.make, *exif.model))
      return std::max(image_width, image_height) / *sensor_mm;
  }
  return std::nullopt;
}

Status ExifScaleOptions::Check() const {
  if (!(central_fraction > 0.0 && central_fraction <= 1.0))
    return Status(StatusCode::kInvalidArgument, "exif scale: central_fraction must be in (0, 1]");
  if (min_central_points < 1 || !(outlier_sigmas > 0.0) || systematic_relative_sigma < 0.0)
    return Status(StatusCode::kInvalidArgument,
                  "exif scale: min_central_points >= 1, outlier_sigmas > 0, systematic_relative_sigma >= 0");
  return Status::Ok();
}

StatusOr<ScaleEstimate> EstimateScaleFromExif(const SessionModel& session, const ExifScaleOptions& options,
                                              std::vector<ExifShotScale>* shots_out) {
  VS_RETURN_IF_ERROR(options.Check());
  ExifScaleOptions::Subject subject = options.subject;
  if (subject == ExifScaleOptions::Subject::kAuto)
    subject = session.volume ? ExifScaleOptions::Subject::kObjectCenter : ExifScaleOptions::Subject::kCentralPoints;
  if (subject == ExifScaleOptions::Subject::kObjectCenter && !session.volume)
    return Status(StatusCode::kFailedPrecondition,
                  session.model_dir + "/object.json is missing: the subject depth cannot be the object centre; "
                                      "use the central points instead");

  std::vector<ExifShotScale> shots;
  int no_exif = 0, no_distance = 0, no_sensor = 0, no_depth = 0;
  for (const auto& [id, image] : session.model.images) {
    auto path = session.image_paths.find(id);
    auto camera = session.model.cameras.find(image.camera_id);
    if (path == session.image_paths.end() || camera == session.model.cameras.end()) continue;
    StatusOr<ExifInfo> exif = ReadExif(path->second);
    if (!exif.ok() || exif->empty() || !exif->focal_length_mm) {
      ++no_exif;
      continue;
    }
    if (!exif->subject_distance_m || !(*exif->subject_distance_m > 0)) {
      ++no_distance;
      continue;
    }
    const CameraIntrinsics& intrinsics = camera->second.intrinsics;
    std::optional<double> px_per_mm = SensorPixelsPerMm(*exif, intrinsics.width, intrinsics.height);
    if (!px_per_mm) {
      ++no_sensor;
      continue;
    }
    std::optional<double> depth;
    if (subject == ExifScaleOptions::Subject::kObjectCenter) {
      const double z = (image.cam_from_world * session.volume->center).z();
      if (z > 0) depth = z;
    } else {
      depth = CentralPointsDepth(session.model, image, intrinsics, options);
    }
    if (!depth) {
      ++no_depth;
      continue;
    }
    ExifShotScale shot;
    shot.image_name = image.name;
    shot.input = {*exif->focal_length_mm, *px_per_mm, *exif->subject_distance_m, FocalPx(intrinsics), *depth};
    std::optional<double> s = ExifScaleMetresPerUnit(shot.input);
    if (!s) {
      ++no_depth;
      continue;
    }
    shot.m_per_unit = *s;
    shots.push_back(shot);
  }
  if (shots.empty()) {
    std::ostringstream msg;
    msg << session.session_dir << ": no shot gives an EXIF scale (" << session.model.images.size() << " images: "
        << no_exif << " without EXIF FocalLength, " << no_distance << " without SubjectDistance, " << no_sensor
        << " without focal-plane resolution or a known sensor, " << no_depth
        << " without a usable subject depth); give a marker (--marker-mm) or a reference length "
           "(--reference-mm D --between A B)";
    return Status(StatusCode::kNotFound, msg.str());
  }

  std::vector<double> values;
  for (const ExifShotScale& s : shots) values.push_back(s.m_per_unit);
  const double median = Median(values);
  std::vector<double> deviations;
  for (double v : values) deviations.push_back(std::abs(v - median));
  const double robust_sigma = 1.4826 * Median(deviations);
  std::vector<double> inliers;
  // Shots that agree to 1e-6 are never outliers (exact synthetic EXIF has a MAD of ~0).
  const double threshold = std::max(options.outlier_sigmas * robust_sigma, 1e-6 * median);
  for (ExifShotScale& s : shots) {
    s.inlier = std::abs(s.m_per_unit - median) <= threshold;
    if (s.inlier) inliers.push_back(s.m_per_unit);
  }
  ScaleEstimate estimate;
  estimate.source = "exif";
  if (inliers.empty())  // a tiny outlier_sigmas can reject both of two shots
    return Status(StatusCode::kInvalidArgument,
                  "EXIF scale: every shot's scale is an outlier at outlier_sigmas " +
                      std::to_string(options.outlier_sigmas) + "; use a larger value (default 3)");
  estimate.m_per_unit = Median(inliers);
  estimate.num_samples = static_cast<int>(inliers.size());
  // The median's standard error (~1.25 sigma / sqrt(n)) plus the systematic floor.
  const double statistical = 1.2533 * robust_sigma / estimate.m_per_unit / std::sqrt(static_cast<double>(inliers.size()));
  estimate.relative_sigma =
      std::sqrt(statistical * statistical + options.systematic_relative_sigma * options.systematic_relative_sigma);
  estimate.detail = "seed 002 eq. 1 over " + std::to_string(inliers.size()) + " of " +
                    std::to_string(shots.size()) + " shots with SubjectDistance (subject depth: " +
                    (subject == ExifScaleOptions::Subject::kObjectCenter ? "object centre" : "central points") +
                    "; per-shot spread " + Fixed(100.0 * robust_sigma / estimate.m_per_unit, 2) + " %)";
  if (shots_out) *shots_out = std::move(shots);
  return estimate;
}

Status MarkerScaleOptions::Check() const {
  if (!(marker_side_mm > 0.0))
    return Status(StatusCode::kInvalidArgument, "marker scale: give the printed marker's side length in mm (> 0)");
  if (min_views < 2 || !(max_reprojection_px > 0.0) || systematic_relative_sigma < 0.0)
    return Status(StatusCode::kInvalidArgument,
                  "marker scale: min_views >= 2, max_reprojection_px > 0, systematic_relative_sigma >= 0");
  return DictionaryByName(dictionary).status();
}

StatusOr<ScaleEstimate> EstimateScaleFromMarkers(const SessionModel& session, const MarkerScaleOptions& options,
                                                 std::vector<MarkerSighting>* sightings_out) {
  VS_RETURN_IF_ERROR(options.Check());
  StatusOr<cv::Ptr<cv::aruco::Dictionary>> dictionary = DictionaryByName(options.dictionary);
  if (!dictionary.ok()) return dictionary.status();
  cv::Ptr<cv::aruco::DetectorParameters> params = cv::aruco::DetectorParameters::create();
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;

  // Per marker id: the images that see it, with the four corners in normalized coordinates.
  struct View {
    image_id_t image_id;
    Eigen::Matrix<double, 3, 4> pose;
    double focal_px;
    std::array<Eigen::Vector2d, 4> corners;
  };
  std::map<int, std::vector<View>> views;
  int searched = 0;
  for (const auto& [id, image] : session.model.images) {
    auto path = session.image_paths.find(id);
    auto camera = session.model.cameras.find(image.camera_id);
    if (path == session.image_paths.end() || camera == session.model.cameras.end()) continue;
    cv::Mat gray = cv::imread(path->second, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) return Status(StatusCode::kCorrupt, path->second + ": cannot decode the image");
    ++searched;
    std::vector<std::vector<cv::Point2f>> corners;
    std::vector<int> ids;
    cv::aruco::detectMarkers(gray, *dictionary, corners, ids, params);
    if (options.on_progress)
      options.on_progress("markers in " + image.name + ": " + std::to_string(ids.size()));
    if (ids.empty()) continue;
    const CameraIntrinsics& intrinsics = camera->second.intrinsics;
    // The model camera may describe another size than the decoded file (a resized copy).
    const double sx = static_cast<double>(intrinsics.width) / gray.cols;
    const double sy = static_cast<double>(intrinsics.height) / gray.rows;
    const cv::Matx33d K = intrinsics.OpenCvK();
    const std::vector<double> dist = intrinsics.DistortionCoeffs();
    for (size_t m = 0; m < ids.size(); ++m) {
      if (options.refine_edges) RefineCornersByEdges(gray, &corners[m]);
      std::vector<cv::Point2f> scaled;
      for (const cv::Point2f& c : corners[m]) scaled.emplace_back(c.x * sx, c.y * sy);
      std::vector<cv::Point2f> normalized;
      cv::undistortPoints(scaled, normalized, K, dist);
      View view{id, image.cam_from_world.ToMatrix(), FocalPx(intrinsics), {}};
      for (int k = 0; k < 4; ++k) view.corners[k] = Eigen::Vector2d(normalized[k].x, normalized[k].y);
      views[ids[m]].push_back(view);
    }
  }

  std::vector<MarkerSighting> sightings;
  for (const auto& [marker_id, marker_views] : views) {
    if (static_cast<int>(marker_views.size()) < options.min_views) continue;
    MarkerSighting sighting;
    sighting.marker_id = marker_id;
    sighting.num_views = static_cast<int>(marker_views.size());
    double sq_error = 0.0;
    int num_obs = 0;
    bool ok = true;
    for (int k = 0; k < 4 && ok; ++k) {
      std::vector<Eigen::Matrix<double, 3, 4>> poses;
      std::vector<Eigen::Vector2d> xs;
      std::vector<double> focals;
      for (const View& v : marker_views) {
        poses.push_back(v.pose);
        xs.push_back(v.corners[k]);
        focals.push_back(v.focal_px);
      }
      std::optional<Eigen::Vector3d> X = TriangulateNormalized(poses, xs);
      // Drop observations that disagree (a mis-detection in one view), then triangulate again.
      for (int pass = 0; pass < 2 && X; ++pass) {
        std::vector<Eigen::Matrix<double, 3, 4>> keep_poses;
        std::vector<Eigen::Vector2d> keep_xs;
        std::vector<double> keep_focals;
        for (size_t i = 0; i < poses.size(); ++i) {
          const Eigen::Vector3d x = poses[i] * X->homogeneous();
          const double err = x.z() > 0 ? focals[i] * (x.hnormalized() - xs[i]).norm() : 1e9;
          if (err <= options.max_reprojection_px) {
            keep_poses.push_back(poses[i]);
            keep_xs.push_back(xs[i]);
            keep_focals.push_back(focals[i]);
          }
        }
        if (keep_poses.size() < 2) {
          X.reset();
          break;
        }
        poses = keep_poses;
        xs = keep_xs;
        focals = keep_focals;
        X = TriangulateNormalized(poses, xs);
      }
      if (!X) {
        ok = false;
        break;
      }
      for (size_t i = 0; i < poses.size(); ++i) {
        const Eigen::Vector3d x = poses[i] * X->homogeneous();
        sq_error += std::pow(focals[i] * (x.hnormalized() - xs[i]).norm(), 2);
        ++num_obs;
      }
      sighting.corners.push_back(*X);
    }
    if (!ok) continue;
    std::vector<double> sides;
    for (int k = 0; k < 4; ++k) sides.push_back((sighting.corners[k] - sighting.corners[(k + 1) % 4]).norm());
    double mean = 0.0, var = 0.0;
    for (double s : sides) mean += s / 4.0;
    for (double s : sides) var += (s - mean) * (s - mean) / 3.0;
    sighting.mean_side_units = mean;
    sighting.side_spread = std::sqrt(var) / mean;
    sighting.rms_reprojection_px = std::sqrt(sq_error / std::max(1, num_obs));
    sightings.push_back(sighting);
  }
  if (sightings.empty())
    return Status(StatusCode::kNotFound, session.session_dir + ": no " + options.dictionary +
                                             " marker is seen in " + std::to_string(options.min_views) +
                                             " or more of the " + std::to_string(searched) +
                                             " model images; put the printed marker flat next to the object, "
                                             "visible in several shots, or check --marker-dictionary");

  std::vector<double> scales;
  double spread_sq = 0.0;
  int views_total = 0;
  for (const MarkerSighting& s : sightings) {
    scales.push_back(options.marker_side_mm / 1000.0 / s.mean_side_units);
    spread_sq += s.side_spread * s.side_spread;
    views_total += s.num_views;
  }
  ScaleEstimate estimate;
  estimate.source = "marker";
  estimate.m_per_unit = Median(scales);
  estimate.num_samples = views_total;
  // The mean of four sides has about spread / 2 error; markers average further.
  const double statistical = std::sqrt(spread_sq / sightings.size()) / 2.0 / std::sqrt(static_cast<double>(sightings.size()));
  estimate.relative_sigma = std::sqrt(statistical * statistical +
                                      options.systematic_relative_sigma * options.systematic_relative_sigma);
  estimate.detail = std::to_string(sightings.size()) + " " + options.dictionary + " marker(s) of " +
                    Fixed(options.marker_side_mm, 2) + " mm, " + std::to_string(views_total) + " sightings";
  if (sightings_out) *sightings_out = std::move(sightings);
  return estimate;
}

StatusOr<Eigen::Vector3d> ResolveModelPoint(const SparseModel& model, const std::string& spec) {
  if (spec.empty()) return Status(StatusCode::kInvalidArgument, "empty point: give \"X,Y,Z\" or an image name");
  if (const ModelImage* image = model.FindImageByName(spec)) return CameraCenter(image->cam_from_world);
  std::vector<double> values;
  std::stringstream in(spec);
  std::string item;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(v)) {
      values.clear();
      break;
    }
    values.push_back(v);
  }
  if (values.size() == 3) return Eigen::Vector3d(values[0], values[1], values[2]);
  if (spec.find(',') != std::string::npos)
    return Status(StatusCode::kInvalidArgument, "point '" + spec + "' is not three numbers \"X,Y,Z\"");
  std::string names;
  int listed = 0;
  for (const auto& [id, image] : model.images) {
    if (listed++ == 3) break;
    names += (names.empty() ? "" : ", ") + image.name;
  }
  return Status(StatusCode::kNotFound, "'" + spec + "' is neither \"X,Y,Z\" nor a model image (e.g. " + names + ")");
}

Status ReferenceLength::Check() const {
  if (!(distance_mm > 0.0)) return Status(StatusCode::kInvalidArgument, "reference length: distance must be > 0 mm");
  if (!(sigma_mm > 0.0)) return Status(StatusCode::kInvalidArgument, "reference length: sigma must be > 0 mm");
  return Status::Ok();
}

StatusOr<ScaleEstimate> EstimateScaleFromReference(const SparseModel& model, const ReferenceLength& reference) {
  VS_RETURN_IF_ERROR(reference.Check());
  StatusOr<Eigen::Vector3d> a = ResolveModelPoint(model, reference.point_a);
  if (!a.ok()) return a.status();
  StatusOr<Eigen::Vector3d> b = ResolveModelPoint(model, reference.point_b);
  if (!b.ok()) return b.status();
  const double units = (*a - *b).norm();
  if (!(units > 0.0))
    return Status(StatusCode::kInvalidArgument, "reference length: '" + reference.point_a + "' and '" +
                                                    reference.point_b + "' are the same point in the model");
  ScaleEstimate estimate;
  estimate.source = "reference";
  estimate.m_per_unit = reference.distance_mm / 1000.0 / units;
  estimate.relative_sigma = reference.sigma_mm / reference.distance_mm;
  estimate.num_samples = 1;
  estimate.detail = Fixed(reference.distance_mm, 2) + " mm between " + reference.point_a + " and " +
                    reference.point_b + " (" + Fixed(units, 6) + " model units)";
  return estimate;
}

StatusOr<ScaleEstimate> CombineScaleEstimates(const std::vector<ScaleEstimate>& estimates) {
  if (estimates.empty()) return Status(StatusCode::kNotFound, "no scale estimate to combine");
  if (estimates.size() == 1) return estimates[0];
  double weight_sum = 0.0, log_sum = 0.0;
  ScaleEstimate combined;
  std::vector<const ScaleEstimate*> ordered;
  for (const ScaleEstimate& e : estimates) ordered.push_back(&e);
  // Most precise first in the name.
  std::sort(ordered.begin(), ordered.end(),
            [](const ScaleEstimate* a, const ScaleEstimate* b) { return a->relative_sigma < b->relative_sigma; });
  for (const ScaleEstimate* e : ordered) {
    VS_CHECK(e->m_per_unit > 0.0);
    // In log space the relative sigma is the sigma of log(scale); an exact
    // source (sigma 0) is floored so that it dominates without dividing by 0.
    const double sigma = std::max(e->relative_sigma, 1e-9);
    const double w = 1.0 / (sigma * sigma);
    weight_sum += w;
    log_sum += w * std::log(e->m_per_unit);
    combined.source += (combined.source.empty() ? "" : "+") + e->source;
    combined.detail += (combined.detail.empty() ? "" : "; ") + e->source + ": " + e->detail;
    combined.num_samples += e->num_samples;
  }
  combined.m_per_unit = std::exp(log_sum / weight_sum);
  combined.relative_sigma = 1.0 / std::sqrt(weight_sum);
  return combined;
}

}  // namespace viewsphere
