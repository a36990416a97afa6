// COLMAP sparse models (cameras, images, points3D) in memory, read from and
// written to COLMAP 3.8's binary (.bin) and text (.txt) formats.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"

namespace viewsphere {

using camera_id_t = uint32_t;
using image_id_t = uint32_t;
using point3D_id_t = uint64_t;
constexpr point3D_id_t kInvalidPoint3DId = std::numeric_limits<point3D_id_t>::max();

struct ModelCamera {
  camera_id_t camera_id = 0;
  CameraIntrinsics intrinsics;  // model, width, height, params
};

struct ModelPoint2D {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // pixel, COLMAP convention (0.5 = centre of first pixel)
  point3D_id_t point3D_id = kInvalidPoint3DId;
};

struct ModelImage {
  image_id_t image_id = 0;
  camera_id_t camera_id = 0;
  std::string name;
  Rigid3d cam_from_world;
  std::vector<ModelPoint2D> points2D;
};

struct TrackElement {
  image_id_t image_id = 0;
  uint32_t point2D_idx = 0;
};

struct ModelPoint3D {
  point3D_id_t point3D_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  uint8_t rgb[3] = {0, 0, 0};
  double error = -1.0;  // mean reprojection error, pixels (-1 = unknown)
  std::vector<TrackElement> track;
};

struct SparseModel {
  std::map<camera_id_t, ModelCamera> cameras;
  std::map<image_id_t, ModelImage> images;
  std::map<point3D_id_t, ModelPoint3D> points3D;

  const ModelImage* FindImageByName(const std::string& name) const;
  // Consistency: image cameras exist, track elements point at existing
  // images/points2D that refer back to the point. Returns kCorrupt naming
  // the first violation.
  Status Validate() const;
};

enum class ModelFormat { kBinary, kText };

struct ModelReadOptions {
  // points3D.{bin,txt} may be absent (a model of known cameras: cameras and
  // images only); the model then has no points.
  bool points3D_optional = false;
  // Largest |norm - 1| of an image's quaternion as stored: a larger one is no
  // rotation and kCorrupt naming the file and the image. Infinity: any
  // non-zero quaternion is taken and normalized.
  double max_quaternion_norm_error = std::numeric_limits<double>::infinity();
  Status Check() const;
};

// Reads DIR/{cameras,images,points3D}.{bin,txt}; picks binary when both exist.
// kNotFound names the missing file; kCorrupt the file and offset/line at fault,
// and an image name that could lead outside the image folder (empty, absolute,
// a ".." component, a NUL or other control character), naming the image.
StatusOr<SparseModel> ReadSparseModel(const std::string& dir, const ModelReadOptions& options = {});
// Writes the three files atomically (temp + rename) into DIR (created if absent).
Status WriteSparseModel(const SparseModel& model, const std::string& dir, ModelFormat format);

}  // namespace viewsphere
