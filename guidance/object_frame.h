// The object frame: where the object is and which way is up, recovered from a
// reconstruction in SfM's arbitrary gauge (seed 002, section 3.1).
//   centre  = mean of the points' robust centre of mass and the user focus
//             point (least-squares intersection of all optical axes);
//   z-axis  = normal of the regression plane through the camera centres plus
//             a weighted object centre whenever the centres span a
//             well-conditioned plane; the cameras' up only picks its sign;
//   x-axis  = from the centre toward the first shot, projected into the plane.
// Lengths in the frame are in object radii (a robust spread of the points
// around the centre), so every threshold downstream is scale-free.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/geometry.h"
#include "capture/status.h"
#include "guidance/reconstruction_view.h"

namespace viewsphere {

// A position seen from the object centre.
struct SphericalPose {
  double azimuth_deg = 0.0;    // (-180, 180], counter-clockwise seen from +z; 0 = first shot
  double elevation_deg = 0.0;  // [-90, 90], above the horizontal plane
  double distance = 0.0;       // from the object centre, in object radii
};

struct ObjectFrameOptions {
  // Weight of the object centre as an extra point of the regression plane, in
  // cameras (1 = as much as one camera). Keeps the plane from tilting toward a
  // cluster of cameras. It enters at the cameras' height, so it cannot tilt a
  // partial ring toward the object's height.
  double center_weight = 1.0;
  // The regression plane gives z whenever at least 4 camera centres span a
  // well-conditioned plane: their middle singular value is at least this
  // multiple of the smallest (flat, not a blob) ...
  double min_plane_conditioning = 3.0;
  // ... and at least this fraction of the largest (wide, not a line: a ring
  // arc of 90° gives 0.21, 120° 0.3, a full ring 1; 60° 0.12). A short arc's
  // height jitter tilts its plane about the chord by tens of degrees.
  double min_plane_width = 0.2;
  // Ill-conditioned plane: the centres have a main direction (the walk) when
  // their largest singular value is at least this multiple of the middle one;
  // each camera's image axis nearer it is then its horizontal, whatever its roll.
  double min_walk_dominance = 2.0;
  // Points farther than this multiple of the median camera distance from the
  // focus point are background and do not enter the centre of mass.
  double point_gate = 0.6;
  // Fraction of the gated points farthest from their median left out of the
  // trimmed centre of mass (the table and clutter near the object).
  double trim_fraction = 0.25;
  // Object radius = this quantile of the kept points' distances from the centre.
  double radius_quantile = 0.6;
  // Fallback when the plane is ill-conditioned: the horizon of the cameras'
  // horizontal image axes is used when their second-largest over largest
  // scatter eigenvalue is at least this (they must not all be parallel); else the mean up.
  double min_horizon_conditioning = 0.03;
  // Fewer gated points than this: the centre is the focus point alone.
  int min_points = 10;
  Status Check() const;
};

// Where the z-axis came from.
enum class UpSource {
  kRegressionPlane,  // the paper's choice, whenever the centres span a well-conditioned plane
  kCameraHorizon,    // normal of the cameras' horizontal image axes: short arcs, lines of shots
  kMeanUp,           // the cameras' mean up vector: parallel x-axes (e.g. one line of shots)
};
const char* UpSourceName(UpSource source);

struct ObjectFrame {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();        // SfM gauge
  Eigen::Matrix3d sfm_from_object = Eigen::Matrix3d::Identity();  // columns: x, y, z axes in SfM
  double radius = 1.0;                                     // object radius, SfM units
  Eigen::Vector3d focus_point = Eigen::Vector3d::Zero();   // SfM gauge
  Eigen::Vector3d center_of_mass = Eigen::Vector3d::Zero();  // SfM gauge (= focus point when no points)
  int num_center_points = 0;  // points that entered the centre of mass
  UpSource up_source = UpSource::kMeanUp;
  // Middle over smallest singular value of the camera centres (see
  // ObjectFrameOptions::min_plane_conditioning); +inf for exactly coplanar ones.
  double plane_conditioning = 0.0;
  // Middle over largest singular value (see ObjectFrameOptions::min_plane_width).
  double plane_width = 0.0;
  image_id_t reference_image_id = kInvalidImageId;  // the first shot (x-axis)

  Eigen::Vector3d Axis(int i) const { return sfm_from_object.col(i); }
  // SfM position -> object frame (object radii) and back.
  Eigen::Vector3d ToObject(const Eigen::Vector3d& x_sfm) const {
    return sfm_from_object.transpose() * (x_sfm - center) / radius;
  }
  Eigen::Vector3d ToSfm(const Eigen::Vector3d& x_object) const {
    return center + sfm_from_object * x_object * radius;
  }
  // Directions (unit vectors) between the frames.
  Eigen::Vector3d DirectionToObject(const Eigen::Vector3d& d_sfm) const { return sfm_from_object.transpose() * d_sfm; }
  Eigen::Vector3d DirectionToSfm(const Eigen::Vector3d& d_object) const { return sfm_from_object * d_object; }
  // Spherical pose of an SfM position, and of a camera's centre.
  SphericalPose Spherical(const Eigen::Vector3d& x_sfm) const;
  SphericalPose CameraSpherical(const Rigid3d& cam_from_world) const { return Spherical(CameraCenter(cam_from_world)); }
};

// Degrees wrapped into (-180, 180].
double WrapDegrees(double degrees);
// Angle between two vectors in degrees (0 when either is zero).
double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);
// Unit direction of an azimuth / elevation in the object frame.
Eigen::Vector3d DirectionFromAngles(double azimuth_deg, double elevation_deg);
// Object-frame position (object radii) of a spherical pose.
Eigen::Vector3d PositionFromSpherical(const SphericalPose& pose);
SphericalPose SphericalFromPosition(const Eigen::Vector3d& x_object);

// The object frame of `view`'s registered cameras and points.
// kFailedPrecondition when fewer than two cameras are registered.
StatusOr<ObjectFrame> EstimateObjectFrame(const ReconstructionView& view, const ObjectFrameOptions& options);

}  // namespace viewsphere
