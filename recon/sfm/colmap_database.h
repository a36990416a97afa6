// Read access to COLMAP 3.8's SQLite database (database.db as written by
// feature_extractor, the matchers and matches_importer): cameras, images,
// keypoint counts, and per image pair the raw match and verified inlier
// counts. Schema as COLMAP 3.8 creates it:
//   cameras(camera_id, model, width, height, params BLOB of doubles, prior_focal_length)
//   images(image_id, name, camera_id, prior_q*, prior_t*)
//   keypoints / descriptors(image_id, rows, cols, data)
//   matches(pair_id, rows, cols, data)
//   two_view_geometries(pair_id, rows, cols, data, config, F, E, H, qvec, tvec)
// with pair_id = image_id1 * 2147483647 + image_id2, image_id1 < image_id2.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/sqlite_handle.h"


namespace viewsphere {

using camera_id_t = uint32_t;
using image_id_t = uint32_t;
using image_pair_id_t = uint64_t;

// COLMAP's kMaxNumImages, the multiplier of pair ids.
constexpr uint64_t kColmapMaxNumImages = 2147483647;
// The pair id of two images, in either order.
image_pair_id_t ColmapPairId(image_id_t image_id1, image_id_t image_id2);
// The two images of a pair id, smaller id first.
std::pair<image_id_t, image_id_t> ColmapPairImages(image_pair_id_t pair_id);

// COLMAP camera model ids (SIMPLE_PINHOLE = 0 ... THIN_PRISM_FISHEYE = 10),
// read from the one model table, CameraModels() in capture/intrinsics.h.
// Name "" / -1 / 0 for unknown ids and names.
std::string ColmapCameraModelName(int model_id);
int ColmapCameraModelId(const std::string& name);
int ColmapCameraModelNumParams(int model_id);

// Two-view geometry types (TwoViewGeometry::ConfigurationType).
std::string ColmapTwoViewConfigName(int config);  // "calibrated", "planar", ...

struct ColmapCamera {
  camera_id_t camera_id = 0;
  int model_id = -1;
  std::string model;            // "SIMPLE_RADIAL", ...
  int width = 0;
  int height = 0;
  std::vector<double> params;   // in COLMAP's order for `model`
  bool prior_focal_length = false;  // the focal came from EXIF or the user, not a guess

  // As viewsphere intrinsics (source "colmap") when the model is one
  // CameraIntrinsics supports; nullopt otherwise.
  std::optional<CameraIntrinsics> ToIntrinsics() const;
};

struct ColmapImage {
  image_id_t image_id = 0;
  std::string name;             // relative to the image folder
  camera_id_t camera_id = 0;
};

struct ColmapImagePair {
  image_id_t image_id1 = 0;     // smaller id
  image_id_t image_id2 = 0;
  int num_matches = 0;          // raw descriptor matches (matches table)
  int num_inliers = 0;          // geometrically verified (two_view_geometries)
  int config = 0;               // two-view geometry type; 0 = not verified
};

class ColmapDatabase {
 public:
  // Opens read-only. kNotFound when the file does not exist; kCorrupt when it
  // is not an SQLite file or lacks COLMAP's tables.
  static StatusOr<ColmapDatabase> Open(const std::string& path);
  ColmapDatabase(ColmapDatabase&& other) noexcept = default;
  ColmapDatabase& operator=(ColmapDatabase&& other) noexcept = default;
  ColmapDatabase(const ColmapDatabase&) = delete;
  ColmapDatabase& operator=(const ColmapDatabase&) = delete;

  StatusOr<std::vector<ColmapCamera>> Cameras() const;
  // Images in id order (which is not file name order: map by name).
  StatusOr<std::vector<ColmapImage>> Images() const;
  // Keypoints per image id (images without keypoints are absent).
  StatusOr<std::map<image_id_t, int>> KeypointCounts() const;
  // Every pair with matches or a two-view geometry, ordered by pair id.
  StatusOr<std::vector<ColmapImagePair>> ImagePairs() const;

  const std::string& path() const { return path_; }

 private:
  ColmapDatabase(std::string path, sqlite3* db) : path_(std::move(path)), db_(db) {}

  std::string path_;
  SqliteHandle db_;
};

}  // namespace viewsphere
