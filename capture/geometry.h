// Plain geometry types in COLMAP's conventions: a camera looks along its +z,
// x right, y down; `cam_from_world` maps world points into the camera frame.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace viewsphere {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t) : rotation(r.normalized()), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  Rigid3d Inverse() const {
    Eigen::Quaterniond inv = rotation.conjugate();
    return Rigid3d(inv, -(inv * translation));
  }
  Eigen::Matrix<double, 3, 4> ToMatrix() const {
    Eigen::Matrix<double, 3, 4> m;
    m.leftCols<3>() = rotation.toRotationMatrix();
    m.col(3) = translation;
    return m;
  }
};

inline Rigid3d operator*(const Rigid3d& a, const Rigid3d& b) {
  return Rigid3d(a.rotation * b.rotation, a.rotation * b.translation + a.translation);
}

// Camera centre in world coordinates.
inline Eigen::Vector3d CameraCenter(const Rigid3d& cam_from_world) {
  return -(cam_from_world.rotation.conjugate() * cam_from_world.translation);
}
// Optical axis (+z of the camera) in world coordinates.
inline Eigen::Vector3d ViewingDirection(const Rigid3d& cam_from_world) {
  return cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
}
// The camera's "up" (its -y axis) in world coordinates.
inline Eigen::Vector3d CameraUp(const Rigid3d& cam_from_world) {
  return cam_from_world.rotation.conjugate() * -Eigen::Vector3d::UnitY();
}

// A camera at `eye` looking at `target`, with image-up as close to `up` as possible.
inline Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up).normalized();  // image right
  if (!x.allFinite() || x.squaredNorm() < 1e-12) x = z.unitOrthogonal();
  Eigen::Vector3d y = z.cross(x);  // image down
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = x;
  world_from_cam.col(1) = y;
  world_from_cam.col(2) = z;
  Eigen::Matrix3d R = world_from_cam.transpose();
  return Rigid3d(Eigen::Quaterniond(R), -(R * eye));
}

}  // namespace viewsphere
