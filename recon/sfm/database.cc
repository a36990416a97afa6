#include "recon/sfm/database.h"

#include <sqlite3.h>

#include <cmath>
#include <filesystem>

namespace viewsphere {

namespace {

// COLMAP 3.8's schema, as `colmap database_creator` makes it.
constexpr const char* kSchema =
    "CREATE TABLE IF NOT EXISTS cameras (camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, model INTEGER NOT "
    "NULL, width INTEGER NOT NULL, height INTEGER NOT NULL, params BLOB, prior_focal_length INTEGER NOT NULL);"
    "CREATE TABLE IF NOT EXISTS images (image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, name TEXT NOT NULL "
    "UNIQUE, camera_id INTEGER NOT NULL, prior_qw REAL, prior_qx REAL, prior_qy REAL, prior_qz REAL, prior_tx REAL, "
    "prior_ty REAL, prior_tz REAL, CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647), "
    "FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));"
    "CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);"
    "CREATE TABLE IF NOT EXISTS keypoints (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols "
    "INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);"
    "CREATE TABLE IF NOT EXISTS descriptors (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols "
    "INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);"
    "CREATE TABLE IF NOT EXISTS matches (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, cols INTEGER "
    "NOT NULL, data BLOB);"
    "CREATE TABLE IF NOT EXISTS two_view_geometries (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, "
    "cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL, F BLOB, E BLOB, H BLOB, qvec BLOB, tvec BLOB);";

class Statement {
 public:
  Statement(sqlite3* db, const char* sql) { rc_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr); }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  bool ok() const { return rc_ == SQLITE_OK; }
  sqlite3_stmt* get() const { return stmt_; }
  void BindBlob(int index, const void* data, size_t bytes) {
    sqlite3_bind_blob(stmt_, index, data, static_cast<int>(bytes), SQLITE_TRANSIENT);
  }

 private:
  sqlite3_stmt* stmt_ = nullptr;
  int rc_ = SQLITE_ERROR;
};

// 3x3 matrix as COLMAP stores it: row-major doubles.
std::vector<double> RowMajor(const Eigen::Matrix3d& m) {
  std::vector<double> out(9);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r * 3 + c] = m(r, c);
  return out;
}

// Matches as uint32 (idx1, idx2) rows, in COLMAP's order of the pair.
std::vector<uint32_t> MatchBlob(const std::vector<FeatureMatch>& matches, bool swapped) {
  std::vector<uint32_t> data;
  data.reserve(matches.size() * 2);
  for (const FeatureMatch& m : matches) {
    data.push_back(swapped ? m.idx2 : m.idx1);
    data.push_back(swapped ? m.idx1 : m.idx2);
  }
  return data;
}

}  // namespace

StatusOr<SfmDatabase> SfmDatabase::Create(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec))
    return Status(StatusCode::kFailedPrecondition,
                  "database " + path + " already exists; start the reconstruction in an empty workspace folder");
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr) != SQLITE_OK) {
    const std::string message = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    return Status(StatusCode::kIoError,
                  "cannot create database " + path + ": " + message + "; check that the folder is writable");
  }
  SfmDatabase database(path, db);
  sqlite3_busy_timeout(db, 5000);
  // Write-ahead log without a sync per commit: a commit costs no disk flush
  // (~0.1 s each here); a power loss may lose the last shots' rows but never
  // leaves the database inconsistent.
  VS_RETURN_IF_ERROR(database.Exec("PRAGMA journal_mode = WAL", "set the journal mode"));
  VS_RETURN_IF_ERROR(database.Exec("PRAGMA synchronous = NORMAL", "set the synchronous mode"));
  VS_RETURN_IF_ERROR(database.Exec(kSchema, "create COLMAP's tables"));
  return database;
}

Status SfmDatabase::Exec(const char* sql, const std::string& what) {
  char* error = nullptr;
  if (sqlite3_exec(db_.get(), sql, nullptr, nullptr, &error) != SQLITE_OK) {
    const std::string message = error ? error : "unknown error";
    sqlite3_free(error);
    return Status(StatusCode::kIoError, "database " + path_ + ": cannot " + what + ": " + message +
                                            "; check the disk and that no other program writes it");
  }
  return Status::Ok();
}

Status SfmDatabase::BeginTransaction() { return Exec("BEGIN TRANSACTION", "begin a transaction"); }
Status SfmDatabase::Commit() { return Exec("COMMIT", "commit"); }
void SfmDatabase::Rollback() { sqlite3_exec(db_.get(), "ROLLBACK", nullptr, nullptr, nullptr); }

namespace {

Status StepDone(sqlite3* db, sqlite3_stmt* stmt, const std::string& path, const std::string& what) {
  if (sqlite3_step(stmt) != SQLITE_DONE)
    return Status(StatusCode::kIoError, "database " + path + ": cannot write " + what + ": " + sqlite3_errmsg(db) +
                                            "; check the disk and that no other program writes it");
  return Status::Ok();
}

Status PrepareError(sqlite3* db, const std::string& path, const std::string& what) {
  return Status(StatusCode::kCorrupt, "database " + path + ": cannot prepare the write of " + what + ": " +
                                          sqlite3_errmsg(db) + "; start again in an empty workspace");
}

}  // namespace

Status SfmDatabase::WriteCamera(camera_id_t camera_id, const CameraIntrinsics& intrinsics, bool prior_focal_length) {
  VS_CHECK(db_);
  const int model_id = ColmapCameraModelId(intrinsics.model);
  VS_CHECK_MSG(model_id >= 0, "unknown camera model " + intrinsics.model);
  Statement stmt(db_.get(),
                 "INSERT OR REPLACE INTO cameras (camera_id, model, width, height, params, prior_focal_length) "
                 "VALUES (?, ?, ?, ?, ?, ?)");
  if (!stmt.ok()) return PrepareError(db_.get(), path_, "camera");
  sqlite3_bind_int64(stmt.get(), 1, camera_id);
  sqlite3_bind_int(stmt.get(), 2, model_id);
  sqlite3_bind_int(stmt.get(), 3, intrinsics.width);
  sqlite3_bind_int(stmt.get(), 4, intrinsics.height);
  stmt.BindBlob(5, intrinsics.params.data(), intrinsics.params.size() * sizeof(double));
  sqlite3_bind_int(stmt.get(), 6, prior_focal_length ? 1 : 0);
  return StepDone(db_.get(), stmt.get(), path_, "camera " + std::to_string(camera_id));
}

Status SfmDatabase::WriteImage(image_id_t image_id, const std::string& name, camera_id_t camera_id) {
  VS_CHECK(db_);
  Statement stmt(db_.get(), "INSERT INTO images (image_id, name, camera_id) VALUES (?, ?, ?)");
  if (!stmt.ok()) return PrepareError(db_.get(), path_, "image");
  sqlite3_bind_int64(stmt.get(), 1, image_id);
  sqlite3_bind_text(stmt.get(), 2, name.c_str(), -1, SQLITE_TRANSIENT);
  sqlite3_bind_int64(stmt.get(), 3, camera_id);
  return StepDone(db_.get(), stmt.get(), path_, "image " + name);
}

Status SfmDatabase::WriteFeatures(image_id_t image_id, const SiftFeatures& features) {
  VS_CHECK(db_);
  const size_t n = features.keypoints.size();
  std::vector<float> keypoints;
  keypoints.reserve(n * 6);
  for (const SiftKeypoint& kp : features.keypoints) {
    const float c = kp.scale * std::cos(kp.orientation);
    const float s = kp.scale * std::sin(kp.orientation);
    keypoints.insert(keypoints.end(), {kp.x, kp.y, c, -s, s, c});
  }
  {
    Statement stmt(db_.get(), "INSERT OR REPLACE INTO keypoints (image_id, rows, cols, data) VALUES (?, ?, 6, ?)");
    if (!stmt.ok()) return PrepareError(db_.get(), path_, "keypoints");
    sqlite3_bind_int64(stmt.get(), 1, image_id);
    sqlite3_bind_int64(stmt.get(), 2, static_cast<sqlite3_int64>(n));
    stmt.BindBlob(3, keypoints.data(), keypoints.size() * sizeof(float));
    VS_RETURN_IF_ERROR(StepDone(db_.get(), stmt.get(), path_, "keypoints of image " + std::to_string(image_id)));
  }
  Statement stmt(db_.get(), "INSERT OR REPLACE INTO descriptors (image_id, rows, cols, data) VALUES (?, ?, 128, ?)");
  if (!stmt.ok()) return PrepareError(db_.get(), path_, "descriptors");
  sqlite3_bind_int64(stmt.get(), 1, image_id);
  sqlite3_bind_int64(stmt.get(), 2, static_cast<sqlite3_int64>(n));
  stmt.BindBlob(3, features.descriptors.data(), n * 128);
  return StepDone(db_.get(), stmt.get(), path_, "descriptors of image " + std::to_string(image_id));
}

Status SfmDatabase::WriteMatches(image_id_t image_id1, image_id_t image_id2, const std::vector<FeatureMatch>& matches) {
  VS_CHECK(db_);
  VS_CHECK(image_id1 != image_id2);
  const std::vector<uint32_t> data = MatchBlob(matches, image_id1 > image_id2);
  Statement stmt(db_.get(), "INSERT OR REPLACE INTO matches (pair_id, rows, cols, data) VALUES (?, ?, 2, ?)");
  if (!stmt.ok()) return PrepareError(db_.get(), path_, "matches");
  sqlite3_bind_int64(stmt.get(), 1, static_cast<sqlite3_int64>(ColmapPairId(image_id1, image_id2)));
  sqlite3_bind_int64(stmt.get(), 2, static_cast<sqlite3_int64>(matches.size()));
  stmt.BindBlob(3, data.data(), data.size() * sizeof(uint32_t));
  return StepDone(db_.get(), stmt.get(), path_, "matches");
}

Status SfmDatabase::WriteTwoViewGeometry(image_id_t image_id1, image_id_t image_id2,
                                         const DatabaseTwoViewGeometry& geometry) {
  VS_CHECK(db_);
  VS_CHECK(image_id1 != image_id2);
  const bool swapped = image_id1 > image_id2;
  const std::vector<uint32_t> data = MatchBlob(geometry.inliers, swapped);
  // COLMAP's F, E, H and relative pose map the smaller id's image to the
  // other: transpose / invert them when the ids come swapped.
  const Eigen::Matrix3d F = swapped ? Eigen::Matrix3d(geometry.F.transpose()) : geometry.F;
  const Eigen::Matrix3d E = swapped ? Eigen::Matrix3d(geometry.E.transpose()) : geometry.E;
  const Eigen::Matrix3d H =
      swapped && std::abs(geometry.H.determinant()) > 1e-12 ? Eigen::Matrix3d(geometry.H.inverse()) : geometry.H;
  const Rigid3d pose = swapped ? geometry.cam2_from_cam1.Inverse() : geometry.cam2_from_cam1;
  const std::vector<double> f = RowMajor(F), e = RowMajor(E), h = RowMajor(H);
  const double qvec[4] = {pose.rotation.w(), pose.rotation.x(), pose.rotation.y(), pose.rotation.z()};
  const double tvec[3] = {pose.translation.x(), pose.translation.y(), pose.translation.z()};
  Statement stmt(db_.get(),
                 "INSERT OR REPLACE INTO two_view_geometries (pair_id, rows, cols, data, config, F, E, H, qvec, tvec) "
                 "VALUES (?, ?, 2, ?, ?, ?, ?, ?, ?, ?)");
  if (!stmt.ok()) return PrepareError(db_.get(), path_, "two-view geometry");
  sqlite3_bind_int64(stmt.get(), 1, static_cast<sqlite3_int64>(ColmapPairId(image_id1, image_id2)));
  sqlite3_bind_int64(stmt.get(), 2, static_cast<sqlite3_int64>(geometry.inliers.size()));
  stmt.BindBlob(3, data.data(), data.size() * sizeof(uint32_t));
  sqlite3_bind_int(stmt.get(), 4, geometry.config);
  stmt.BindBlob(5, f.data(), 9 * sizeof(double));
  stmt.BindBlob(6, e.data(), 9 * sizeof(double));
  stmt.BindBlob(7, h.data(), 9 * sizeof(double));
  stmt.BindBlob(8, qvec, sizeof(qvec));
  stmt.BindBlob(9, tvec, sizeof(tvec));
  return StepDone(db_.get(), stmt.get(), path_, "two-view geometry");
}

Status SfmDatabase::DeleteImage(image_id_t image_id) {
  VS_CHECK(db_);
  const sqlite3_int64 id = image_id;
  // pair_id = id1 * kMax + id2 with id1 < id2.
  const sqlite3_int64 max = static_cast<sqlite3_int64>(kColmapMaxNumImages);
  const char* statements[] = {
      "DELETE FROM keypoints WHERE image_id = ?1",
      "DELETE FROM descriptors WHERE image_id = ?1",
      "DELETE FROM matches WHERE pair_id % ?2 = ?1 OR pair_id / ?2 = ?1",
      "DELETE FROM two_view_geometries WHERE pair_id % ?2 = ?1 OR pair_id / ?2 = ?1",
      "DELETE FROM images WHERE image_id = ?1",
  };
  for (const char* sql : statements) {
    Statement stmt(db_.get(), sql);
    if (!stmt.ok()) return PrepareError(db_.get(), path_, "deletion");
    sqlite3_bind_int64(stmt.get(), 1, id);
    if (sqlite3_bind_parameter_count(stmt.get()) >= 2) sqlite3_bind_int64(stmt.get(), 2, max);
    VS_RETURN_IF_ERROR(StepDone(db_.get(), stmt.get(), path_, "deletion of image " + std::to_string(image_id)));
  }
  return Status::Ok();
}

}  // namespace viewsphere
