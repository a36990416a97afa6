// Synthetic camera layouts for guidance tests: cameras and points built in a
// known object frame (z up, centre at the origin, unit radius), observed by a
// simple visibility model, then carried into an arbitrary SfM gauge by a
// seeded random similarity transform.
#pragma once

#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "capture/geometry.h"
#include "guidance/reconstruction_view.h"

namespace viewsphere::testing_layouts {

// x_gauge = scale * rotation * x_object + translation.
struct Similarity {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d Apply(const Eigen::Vector3d& x) const { return scale * (rotation * x) + translation; }
  Eigen::Vector3d ApplyDirection(const Eigen::Vector3d& d) const { return rotation * d; }
  Rigid3d CamFromGauge(const Rigid3d& cam_from_object) const;
};

// Uniform random rotation, log-uniform scale in [0.2, 5], translation ~ N(0, 3).
Similarity RandomSimilarity(std::mt19937_64* rng);

struct ShotSpec {
  double azimuth_deg = 0.0;
  double elevation_deg = 20.0;
  double distance = 4.0;  // object radii
  double roll_deg = 0.0;  // about the optical axis
};

// A camera at `shot` looking at `aim` (object frame), image up toward +z, then rolled.
Rigid3d CameraAt(const ShotSpec& shot, const Eigen::Vector3d& aim = Eigen::Vector3d::Zero());
// The same with seeded noise: position sigma (radii), aim sigma and roll sigma (degrees).
Rigid3d NoisyCameraAt(const ShotSpec& shot, double position_sigma, double angle_sigma_deg, std::mt19937_64* rng);

// `count` cameras every `step_deg` of azimuth from `start_deg` at one elevation.
std::vector<ShotSpec> Ring(int count, double step_deg, double elevation_deg, double distance = 4.0,
                           double start_deg = 0.0);

struct SurfacePoint {
  Eigen::Vector3d position;
  Eigen::Vector3d normal;
};
// Points on a closed cylinder of radius 1, height 2 (z in [-1, 1]), area-uniform.
std::vector<SurfacePoint> CylinderPoints(int count, std::mt19937_64* rng);
// Points on the table plane z = -1 between radii 1.1 and `outer_radius`, normals up.
std::vector<SurfacePoint> TablePoints(int count, double outer_radius, std::mt19937_64* rng);

// Every point seen (front-facing within 80°, inside a 70° field of view) by
// at least two of `cameras` becomes a ScenePoint with that track; all in the gauge.
ReconstructionView MakeView(const std::vector<Rigid3d>& cam_from_object, const std::vector<SurfacePoint>& points,
                            const Similarity& gauge_from_object);

}  // namespace viewsphere::testing_layouts
