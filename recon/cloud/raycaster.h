// Segment queries against a triangle mesh, through Embree 3 (libembree-dev):
// whether anything lies between a surface point and a camera. Not Open3D's
// RaycastingScene: on Debian 12 (Open3D 0.16, Embree 3.13.5 built with ray
// masks) its rays carry mask 0 and hit nothing (a ray through a sphere's
// centre returns t = inf), so every occlusion test said "visible". Every ray
// here carries the full mask.
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"

namespace viewsphere {

class MeshRaycaster {
 public:
  // kInvalidArgument for a triangle naming a vertex that does not exist;
  // kInternal when Embree cannot make a device.
  static StatusOr<std::unique_ptr<MeshRaycaster>> Create(const std::vector<Eigen::Vector3d>& vertices,
                                                        const std::vector<Eigen::Vector3i>& triangles);
  ~MeshRaycaster();
  MeshRaycaster(const MeshRaycaster&) = delete;
  MeshRaycaster& operator=(const MeshRaycaster&) = delete;

  // Whether a triangle crosses origin + t * direction for t in (0, 1).
  // Thread-safe (Embree's queries on a committed scene).
  bool Occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;
  // The first t > 0 where origin + t * direction meets a triangle; a
  // negative value when none does within t <= max_t.
  double FirstHit(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_t) const;

 private:
  struct Impl;
  explicit MeshRaycaster(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace viewsphere
