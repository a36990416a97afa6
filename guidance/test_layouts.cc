#include "guidance/test_layouts.h"

#include <algorithm>
#include <cmath>

#include "guidance/object_frame.h"

namespace viewsphere::testing_layouts {
namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
}  // namespace

Rigid3d Similarity::CamFromGauge(const Rigid3d& cam_from_object) const {
  // x_cam = s (R_c x_obj + t_c) in gauge units; x_obj = R^T (x_g - t) / s.
  const Eigen::Quaterniond r = cam_from_object.rotation * rotation.conjugate();
  return Rigid3d(r, scale * cam_from_object.translation - (r * translation));
}

Similarity RandomSimilarity(std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(std::log(0.2), std::log(5.0));
  Similarity s;
  s.rotation = Eigen::Quaterniond(normal(*rng), normal(*rng), normal(*rng), normal(*rng)).normalized();
  s.scale = std::exp(uniform(*rng));
  s.translation = 3.0 * Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng));
  return s;
}

Rigid3d CameraAt(const ShotSpec& shot, const Eigen::Vector3d& aim) {
  const Eigen::Vector3d eye = shot.distance * DirectionFromAngles(shot.azimuth_deg, shot.elevation_deg);
  const Rigid3d look = LookAt(eye, aim, Eigen::Vector3d::UnitZ());
  // Roll about the camera's own z (optical) axis.
  const Eigen::Quaterniond roll(Eigen::AngleAxisd(shot.roll_deg * kDeg, Eigen::Vector3d::UnitZ()));
  return Rigid3d(roll * look.rotation, roll * look.translation);
}

Rigid3d NoisyCameraAt(const ShotSpec& shot, double position_sigma, double angle_sigma_deg, std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  ShotSpec noisy = shot;
  noisy.roll_deg += angle_sigma_deg * normal(*rng);
  Eigen::Vector3d aim(normal(*rng), normal(*rng), normal(*rng));
  aim *= shot.distance * std::tan(angle_sigma_deg * kDeg);
  Rigid3d camera = CameraAt(noisy, aim);
  const Eigen::Vector3d shift = position_sigma * Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng));
  // Moving the centre by `shift` keeps the orientation: t' = t - R shift.
  camera.translation -= camera.rotation * shift;
  return camera;
}

std::vector<ShotSpec> Ring(int count, double step_deg, double elevation_deg, double distance, double start_deg) {
  std::vector<ShotSpec> shots;
  for (int i = 0; i < count; ++i) shots.push_back({start_deg + i * step_deg, elevation_deg, distance, 0.0});
  return shots;
}

std::vector<SurfacePoint> CylinderPoints(int count, std::mt19937_64* rng) {
  // Side area 4 pi, each cap pi: side 2/3 of the points.
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<SurfacePoint> points;
  for (int i = 0; i < count; ++i) {
    const double pick = uniform(*rng);
    const double phi = 2.0 * kPi * uniform(*rng);
    if (pick < 2.0 / 3.0) {
      const Eigen::Vector3d n(std::cos(phi), std::sin(phi), 0.0);
      points.push_back({n + Eigen::Vector3d(0, 0, 2.0 * uniform(*rng) - 1.0), n});
    } else {
      const double r = std::sqrt(uniform(*rng));
      const double z = pick < 5.0 / 6.0 ? 1.0 : -1.0;
      points.push_back({Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z), Eigen::Vector3d(0, 0, z)});
    }
  }
  return points;
}

std::vector<SurfacePoint> TablePoints(int count, double outer_radius, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<SurfacePoint> points;
  const double inner = 1.1;
  for (int i = 0; i < count; ++i) {
    const double r = std::sqrt(inner * inner + uniform(*rng) * (outer_radius * outer_radius - inner * inner));
    const double phi = 2.0 * kPi * uniform(*rng);
    points.push_back({Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), -1.0), Eigen::Vector3d::UnitZ()});
  }
  return points;
}

ReconstructionView MakeView(const std::vector<Rigid3d>& cam_from_object, const std::vector<SurfacePoint>& points,
                            const Similarity& gauge_from_object) {
  ReconstructionView view;
  for (size_t i = 0; i < cam_from_object.size(); ++i)
    view.cameras.push_back({static_cast<image_id_t>(i + 1), gauge_from_object.CamFromGauge(cam_from_object[i]), true});
  for (const SurfacePoint& point : points) {
    ScenePoint scene_point;
    std::vector<Eigen::Vector3d> rays;
    for (size_t i = 0; i < cam_from_object.size(); ++i) {
      const Eigen::Vector3d c = CameraCenter(cam_from_object[i]);
      const Eigen::Vector3d ray = c - point.position;
      if (point.normal.dot(ray) < std::cos(80.0 * kDeg) * ray.norm()) continue;
      if (AngleBetweenDeg(ViewingDirection(cam_from_object[i]), -ray) > 35.0) continue;
      scene_point.track.push_back(static_cast<image_id_t>(i + 1));
      rays.push_back(ray.normalized());
    }
    if (scene_point.track.size() < 2) continue;
    for (size_t a = 0; a < rays.size(); ++a)
      for (size_t b = a + 1; b < rays.size(); ++b)
        scene_point.triangulation_angle_deg = std::max(scene_point.triangulation_angle_deg, AngleBetweenDeg(rays[a], rays[b]));
    scene_point.xyz = gauge_from_object.Apply(point.position);
    view.points.push_back(scene_point);
  }
  return view;
}

}  // namespace viewsphere::testing_layouts
