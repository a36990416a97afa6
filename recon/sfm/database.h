// Writes the SfM engine's features and matches into a COLMAP 3.8 database
// (SQLite, COLMAP's own schema), so that COLMAP's tools (mapper,
// point_triangulator, bundle_adjuster, the GUI) and ColmapDatabase read them:
//   keypoints   float32 rows x, y, a11, a12, a21, a22 (COLMAP's affine form)
//   descriptors uint8 rows of 128 (L1-root, x512, clamped)
//   matches / two_view_geometries  uint32 rows (idx1, idx2) per pair, pair id
//   image_id1 * 2147483647 + image_id2 with image_id1 < image_id2; the
//   geometry's F, E, H row-major 3x3 doubles, qvec (w,x,y,z) and tvec.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "capture/geometry.h"
#include "capture/intrinsics.h"
#include "capture/status.h"
#include "recon/sfm/colmap_database.h"
#include "recon/sfm/features.h"
#include "recon/sfm/sqlite_handle.h"


namespace viewsphere {

// A verified image pair as stored in two_view_geometries.
struct DatabaseTwoViewGeometry {
  int config = 0;                     // COLMAP's TwoViewGeometry type (2 = calibrated)
  std::vector<FeatureMatch> inliers;  // idx1 in the pair's first (smaller id) image
  Eigen::Matrix3d F = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d E = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  Rigid3d cam2_from_cam1;  // relative pose (unit baseline)
};

class SfmDatabase {
 public:
  // Creates a new database at `path` with COLMAP's schema. kFailedPrecondition
  // when the file exists (the engine never overwrites someone's database);
  // kIoError when it cannot be created.
  static StatusOr<SfmDatabase> Create(const std::string& path);
  SfmDatabase(SfmDatabase&& other) noexcept = default;
  SfmDatabase& operator=(SfmDatabase&& other) noexcept = default;
  SfmDatabase(const SfmDatabase&) = delete;
  SfmDatabase& operator=(const SfmDatabase&) = delete;

  // Group several writes into one transaction (one disk sync).
  Status BeginTransaction();
  Status Commit();
  // Undoes the writes since BeginTransaction (after a failed write).
  void Rollback();

  // Inserts (or replaces) camera `camera_id` with COLMAP's model id for `intrinsics.model`.
  Status WriteCamera(camera_id_t camera_id, const CameraIntrinsics& intrinsics, bool prior_focal_length);
  Status WriteImage(image_id_t image_id, const std::string& name, camera_id_t camera_id);
  Status WriteFeatures(image_id_t image_id, const SiftFeatures& features);
  // Raw matches of a pair; `matches` are (idx in image_id1, idx in image_id2)
  // for the ids as given (swapped into COLMAP's order when image_id1 > image_id2).
  Status WriteMatches(image_id_t image_id1, image_id_t image_id2, const std::vector<FeatureMatch>& matches);
  Status WriteTwoViewGeometry(image_id_t image_id1, image_id_t image_id2, const DatabaseTwoViewGeometry& geometry);
  // Deletes an image with its keypoints, descriptors and every pair it is in.
  Status DeleteImage(image_id_t image_id);

  const std::string& path() const { return path_; }

 private:
  SfmDatabase(std::string path, sqlite3* db) : path_(std::move(path)), db_(db) {}
  Status Exec(const char* sql, const std::string& what);

  std::string path_;
  SqliteHandle db_;
};

}  // namespace viewsphere
