// Where the object's support (the table) is, for the steps that need to know
// what is under the object: segment (table points are background, not
// object) and hull (nothing below the table is object). One order for all.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>

#include "recon/sfm/colmap_model.h"
#include "recon/sfm/object_volume.h"

namespace viewsphere {

struct SupportPlane {
  // n.x + d = 0 in model coordinates, unit n toward the object.
  Eigen::Vector4d plane = Eigen::Vector4d(0.0, 0.0, 1.0, 0.0);
  // "object.json" (its support_z: level in the object frame), "clean"
  // (SESSION/dense/support_plane.json), "sparse points" (FitSupportPlane: the
  // table's own tilt) or "sparse points, level" (EstimateSupportHeight): what
  // progress and reports name.
  std::string source;
};

// object.json's support_z when known, else the plane `clean` found, else the
// plane the model's sparse points make under the object (the frame may be
// tilted against the table by a few degrees: the plane keeps the table's
// tilt), else their densest level layer; nullopt when none of them says (an
// object seen without its table; a damaged plane file counts as none).
std::optional<SupportPlane> ResolveSupportPlane(const std::string& session_dir, const ObjectVolume& volume,
                                                const SparseModel& model);

}  // namespace viewsphere
