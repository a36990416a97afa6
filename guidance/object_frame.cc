#include "guidance/object_frame.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

#include "capture/stats.h"

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
// Mean cosine between the cameras' image-up and the regression plane's normal
// above which it gives the normal its sign (60°: cameras on their side fall below).
constexpr double kClearUpCos = 0.5;

// Least-squares intersection of the optical axes: argmin sum of squared
// distances to the lines (C_i, v_i). Returns false when the axes are (nearly)
// parallel and the point is undetermined.
bool FocusPoint(const std::vector<Eigen::Vector3d>& centers, const std::vector<Eigen::Vector3d>& axes,
                Eigen::Vector3d* focus) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < centers.size(); ++i) {
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - axes[i] * axes[i].transpose();
    a += p;
    b += p * centers[i];
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(a);
  if (eig.eigenvalues()(0) < 1e-3 * static_cast<double>(centers.size())) return false;
  *focus = a.ldlt().solve(b);
  return focus->allFinite();
}

}  // namespace

Status ObjectFrameOptions::Check() const {
  if (!(center_weight >= 0.0)) return Status(StatusCode::kInvalidArgument, "object frame: center_weight must be >= 0");
  if (!(min_plane_conditioning >= 1.0))
    return Status(StatusCode::kInvalidArgument, "object frame: min_plane_conditioning must be >= 1");
  if (!(min_plane_width > 0.0 && min_plane_width <= 1.0))
    return Status(StatusCode::kInvalidArgument, "object frame: min_plane_width must be in (0, 1]");
  if (!(min_walk_dominance >= 1.0))
    return Status(StatusCode::kInvalidArgument, "object frame: min_walk_dominance must be >= 1");
  if (!(point_gate > 0.0)) return Status(StatusCode::kInvalidArgument, "object frame: point_gate must be > 0");
  if (!(trim_fraction >= 0.0 && trim_fraction < 1.0))
    return Status(StatusCode::kInvalidArgument, "object frame: trim_fraction must be in [0, 1)");
  if (!(radius_quantile > 0.0 && radius_quantile <= 1.0))
    return Status(StatusCode::kInvalidArgument, "object frame: radius_quantile must be in (0, 1]");
  if (!(min_horizon_conditioning >= 0.0 && min_horizon_conditioning <= 1.0))
    return Status(StatusCode::kInvalidArgument, "object frame: min_horizon_conditioning must be in [0, 1]");
  if (min_points < 1) return Status(StatusCode::kInvalidArgument, "object frame: min_points must be >= 1");
  return Status::Ok();
}

const char* UpSourceName(UpSource source) {
  switch (source) {
    case UpSource::kRegressionPlane: return "regression plane";
    case UpSource::kCameraHorizon: return "camera horizon";
    case UpSource::kMeanUp: return "mean camera up";
  }
  return "unknown";
}

double WrapDegrees(double degrees) {
  double wrapped = std::fmod(degrees, 360.0);
  if (wrapped <= -180.0) wrapped += 360.0;
  if (wrapped > 180.0) wrapped -= 360.0;
  return wrapped;
}

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double na = a.norm(), nb = b.norm();
  if (na == 0.0 || nb == 0.0) return 0.0;
  // atan2 of |a x b| and a.b is accurate at small and large angles alike.
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}

Eigen::Vector3d DirectionFromAngles(double azimuth_deg, double elevation_deg) {
  const double az = azimuth_deg * kDeg, el = elevation_deg * kDeg;
  return Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

Eigen::Vector3d PositionFromSpherical(const SphericalPose& pose) {
  return pose.distance * DirectionFromAngles(pose.azimuth_deg, pose.elevation_deg);
}

SphericalPose SphericalFromPosition(const Eigen::Vector3d& x) {
  SphericalPose pose;
  pose.distance = x.norm();
  if (pose.distance == 0.0) return pose;
  pose.azimuth_deg = (x.x() == 0.0 && x.y() == 0.0) ? 0.0 : WrapDegrees(std::atan2(x.y(), x.x()) / kDeg);
  pose.elevation_deg = std::asin(std::clamp(x.z() / pose.distance, -1.0, 1.0)) / kDeg;
  return pose;
}

SphericalPose ObjectFrame::Spherical(const Eigen::Vector3d& x_sfm) const { return SphericalFromPosition(ToObject(x_sfm)); }

StatusOr<ObjectFrame> EstimateObjectFrame(const ReconstructionView& view, const ObjectFrameOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  std::vector<Eigen::Vector3d> centers, axes, ups, rights;
  image_id_t reference = kInvalidImageId;
  for (const CameraPose& camera : view.cameras) {
    if (!camera.registered) continue;
    if (reference == kInvalidImageId) reference = camera.image_id;
    centers.push_back(CameraCenter(camera.cam_from_world));
    axes.push_back(ViewingDirection(camera.cam_from_world));
    ups.push_back(CameraUp(camera.cam_from_world));
    rights.push_back(camera.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitX());
  }
  const size_t n = centers.size();
  if (n < 2)
    return Status(StatusCode::kFailedPrecondition,
                  "the reconstruction has " + std::to_string(n) +
                      " registered shot(s); take at least two overlapping shots of the object first");

  ObjectFrame frame;
  frame.reference_image_id = reference;
  Eigen::Vector3d mean_center = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& c : centers) mean_center += c;
  mean_center /= static_cast<double>(n);

  // User focus point. Parallel optical axes leave it undetermined along them:
  // then take the point on the mean axis nearest to the points' median, or one
  // mean baseline ahead of the cameras when there are no points.
  if (!FocusPoint(centers, axes, &frame.focus_point)) {
    Eigen::Vector3d mean_axis = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& a : axes) mean_axis += a;
    mean_axis.normalize();
    double depth = 0.0;
    if (!view.points.empty()) {
      std::vector<double> depths;
      for (const ScenePoint& p : view.points) depths.push_back((p.xyz - mean_center).dot(mean_axis));
      depth = Median(std::move(depths));
    }
    if (!(depth > 0.0)) {
      double baseline = 0.0;
      for (const Eigen::Vector3d& c : centers) baseline = std::max(baseline, (c - mean_center).norm());
      depth = std::max(baseline, 1.0);
    }
    frame.focus_point = mean_center + depth * mean_axis;
  }

  // Robust centre of mass of the points near the focus point: gate by the
  // camera distance, then a trimmed mean around the coordinate-wise median.
  std::vector<double> camera_distances;
  for (const Eigen::Vector3d& c : centers) camera_distances.push_back((c - frame.focus_point).norm());
  const double median_camera_distance = Median(camera_distances);
  std::vector<Eigen::Vector3d> gated;
  for (const ScenePoint& p : view.points)
    if ((p.xyz - frame.focus_point).norm() <= options.point_gate * median_camera_distance) gated.push_back(p.xyz);
  std::vector<Eigen::Vector3d> kept;
  if (static_cast<int>(gated.size()) >= options.min_points) {
    Eigen::Vector3d median;
    for (int k = 0; k < 3; ++k) {
      std::vector<double> coords;
      coords.reserve(gated.size());
      for (const Eigen::Vector3d& p : gated) coords.push_back(p[k]);
      median[k] = Median(std::move(coords));
    }
    std::vector<std::pair<double, size_t>> by_distance;
    for (size_t i = 0; i < gated.size(); ++i) by_distance.emplace_back((gated[i] - median).norm(), i);
    std::sort(by_distance.begin(), by_distance.end());
    const size_t keep = std::max<size_t>(1, static_cast<size_t>((1.0 - options.trim_fraction) * static_cast<double>(gated.size())));
    frame.center_of_mass.setZero();
    for (size_t i = 0; i < keep; ++i) {
      kept.push_back(gated[by_distance[i].second]);
      frame.center_of_mass += kept.back();
    }
    frame.center_of_mass /= static_cast<double>(keep);
    frame.num_center_points = static_cast<int>(keep);
    frame.center = 0.5 * (frame.center_of_mass + frame.focus_point);
  } else {
    frame.center_of_mass = frame.focus_point;
    frame.center = frame.focus_point;
  }

  // Object radius: a quantile of the kept points' spread; without points a
  // typical framing (the object fills about a third of the view distance).
  if (!kept.empty()) {
    std::vector<double> spread;
    for (const Eigen::Vector3d& p : kept) spread.push_back((p - frame.center).norm());
    frame.radius = QuantileInPlace(&spread, options.radius_quantile);
  }
  if (!(frame.radius > 1e-9 * median_camera_distance) || kept.empty()) frame.radius = median_camera_distance / 3.0;

  Eigen::Vector3d mean_up = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& u : ups) mean_up += u;
  if (mean_up.norm() < 1e-9) mean_up = ups.front();
  mean_up.normalize();
  // Sign of a z candidate: the cameras' image-up when it clearly points along
  // it on average; cameras held on their side (portrait, a rolled ring) have it
  // across, and then the side of the object the cameras are on decides (people
  // shoot objects from above more than from below).
  auto oriented = [&](Eigen::Vector3d z) {
    double up_cos = 0.0;
    for (const Eigen::Vector3d& u : ups) up_cos += u.dot(z) / static_cast<double>(n);
    const double side = z.dot(mean_center - frame.center);
    if (std::abs(up_cos) >= kClearUpCos ? up_cos < 0.0 : side < 0.0) z = -z;
    return z;
  };

  // The camera centres' principal directions: singular values s1 >= s2 >= s3
  // (square roots of the covariance's eigenvalues, ascending in Eigen).
  Eigen::Matrix3d camera_cov = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& c : centers) camera_cov += (c - mean_center) * (c - mean_center).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> camera_eig(camera_cov);
  const Eigen::Vector3d singular = camera_eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  // Coplanar centres (s3 = 0) are perfectly conditioned; a line or a point (s2 = 0) not at all.
  frame.plane_conditioning = singular(1) <= 0.0   ? 0.0
                             : singular(0) <= 0.0 ? std::numeric_limits<double>::infinity()
                                                  : singular(1) / singular(0);
  frame.plane_width = singular(2) > 0.0 ? singular(1) / singular(2) : 0.0;

  // z-axis (seed 002): the normal of the regression plane of the camera
  // centres whenever they span a well-conditioned plane; the cameras' up
  // vectors only give it its sign, so the rolls do not enter. The weighted
  // object centre enters at the cameras' height (projected along the
  // cameras-only normal): on a full ring it lies on the axis and changes
  // nothing, on a partial ring the centre below the arc would tilt the plane
  // about the chord by up to the cameras' elevation.
  Eigen::Vector3d up = mean_up;
  frame.up_source = UpSource::kMeanUp;
  if (n >= 4 && frame.plane_conditioning >= options.min_plane_conditioning &&
      frame.plane_width >= options.min_plane_width) {
    const Eigen::Vector3d normal0 = camera_eig.eigenvectors().col(0);
    const Eigen::Vector3d lifted = frame.center + (mean_center - frame.center).dot(normal0) * normal0;
    const double w_center = options.center_weight;
    const double total = static_cast<double>(n) + w_center;
    const Eigen::Vector3d mean = (mean_center * static_cast<double>(n) + w_center * lifted) / total;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& c : centers) cov += (c - mean) * (c - mean).transpose();
    cov += w_center * (lifted - mean) * (lifted - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    up = oriented(eig.eigenvectors().col(0));
    frame.up_source = UpSource::kRegressionPlane;
  } else {
    // Ill-conditioned plane (a short arc, a line of shots): the horizon. A
    // camera held level has one image axis horizontal, along the way the
    // person walks: per camera the image axis (right or up) nearer the
    // centres' main direction when there is one (so portrait and landscape
    // shots agree), else the image x-axis (landscape). Up is the direction
    // most orthogonal to those horizontals; the mean up would lean toward the
    // object by the cameras' pitch.
    const Eigen::Vector3d walk = camera_eig.eigenvectors().col(2);
    const bool has_walk = singular(2) > 0.0 && singular(2) >= options.min_walk_dominance * singular(1);
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      const bool portrait = has_walk && std::abs(ups[i].dot(walk)) > std::abs(rights[i].dot(walk));
      const Eigen::Vector3d& horizontal = portrait ? ups[i] : rights[i];
      scatter += horizontal * horizontal.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
    const double largest = eig.eigenvalues()(2);
    if (largest > 0.0 && eig.eigenvalues()(1) / largest >= options.min_horizon_conditioning) {
      up = oriented(eig.eigenvectors().col(0));
      frame.up_source = UpSource::kCameraHorizon;
    }
  }
  up.normalize();

  // x-axis: toward the first shot, projected into the horizontal plane.
  const Eigen::Vector3d to_reference = centers.front() - frame.center;
  Eigen::Vector3d x = to_reference - to_reference.dot(up) * up;
  if (x.norm() < 1e-6 * std::max(1e-12, to_reference.norm())) {
    // First shot straight above or below the centre: its image-right axis is horizontal.
    x = rights.front() - rights.front().dot(up) * up;
    if (x.norm() < 1e-9) x = up.unitOrthogonal();
  }
  x.normalize();
  frame.sfm_from_object.col(0) = x;
  frame.sfm_from_object.col(1) = up.cross(x);
  frame.sfm_from_object.col(2) = up;
  return frame;
}

}  // namespace viewsphere
