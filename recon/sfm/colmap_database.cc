#include "recon/sfm/colmap_database.h"

#include <sqlite3.h>

#include <cstring>
#include <filesystem>
#include <set>

namespace viewsphere {

void SqliteCloser::operator()(sqlite3* db) const {
  if (db) sqlite3_close(db);
}

namespace {

// A prepared statement, finalized when it goes out of scope.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) { rc_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr); }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  bool ok() const { return rc_ == SQLITE_OK; }
  sqlite3_stmt* get() const { return stmt_; }

 private:
  sqlite3_stmt* stmt_ = nullptr;
  int rc_ = SQLITE_ERROR;
};

Status SqliteError(sqlite3* db, const std::string& path, const std::string& what) {
  const int code = sqlite3_errcode(db);
  const StatusCode status_code =
      (code == SQLITE_BUSY || code == SQLITE_LOCKED) ? StatusCode::kBusy
      : (code == SQLITE_IOERR || code == SQLITE_CANTOPEN) ? StatusCode::kIoError
                                                          : StatusCode::kCorrupt;
  std::string hint = status_code == StatusCode::kBusy ? "; another process holds it locked, retry when colmap is done"
                                                      : "; recreate it with colmap feature_extractor";
  return Status(status_code, "COLMAP database " + path + ": " + what + ": " + sqlite3_errmsg(db) + hint);
}

// Runs `sql` and calls `row` for every result row; stops at the first
// error `row` returns.
template <typename RowFn>
Status ForEachRow(sqlite3* db, const std::string& path, const char* sql, const char* what, RowFn row) {
  Statement stmt(db, sql);
  if (!stmt.ok()) return SqliteError(db, path, std::string("cannot read ") + what);
  while (true) {
    const int rc = sqlite3_step(stmt.get());
    if (rc == SQLITE_DONE) return Status::Ok();
    if (rc != SQLITE_ROW) return SqliteError(db, path, std::string("cannot read ") + what);
    VS_RETURN_IF_ERROR(row(stmt.get()));
  }
}

}  // namespace

image_pair_id_t ColmapPairId(image_id_t image_id1, image_id_t image_id2) {
  if (image_id1 > image_id2) std::swap(image_id1, image_id2);
  return kColmapMaxNumImages * image_id1 + image_id2;
}

std::pair<image_id_t, image_id_t> ColmapPairImages(image_pair_id_t pair_id) {
  const image_id_t image_id2 = static_cast<image_id_t>(pair_id % kColmapMaxNumImages);
  const image_id_t image_id1 = static_cast<image_id_t>((pair_id - image_id2) / kColmapMaxNumImages);
  return {image_id1, image_id2};
}

std::string ColmapCameraModelName(int model_id) {
  const CameraModelInfo* m = FindCameraModelById(model_id);
  return m ? m->name : "";
}

int ColmapCameraModelId(const std::string& name) {
  const CameraModelInfo* m = FindCameraModel(name);
  return m ? m->colmap_id : -1;
}

int ColmapCameraModelNumParams(int model_id) {
  const CameraModelInfo* m = FindCameraModelById(model_id);
  return m ? m->num_params : 0;
}

std::string ColmapTwoViewConfigName(int config) {
  static const char* const kNames[] = {"undefined", "degenerate", "calibrated", "uncalibrated", "planar",
                                       "panoramic", "planar_or_panoramic", "watermark", "multiple"};
  if (config < 0 || config >= static_cast<int>(std::size(kNames))) return "unknown";
  return kNames[config];
}

std::optional<CameraIntrinsics> ColmapCamera::ToIntrinsics() const {
  if (CameraModelNumParams(model) == 0) return std::nullopt;
  CameraIntrinsics k;
  k.model = model;
  k.width = width;
  k.height = height;
  k.params = params;
  k.source = "colmap";
  if (!k.Check().ok()) return std::nullopt;
  return k;
}

StatusOr<ColmapDatabase> ColmapDatabase::Open(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    return Status(StatusCode::kNotFound,
                  "COLMAP database " + path + " does not exist; run colmap feature_extractor to create it");
  if (!std::filesystem::is_regular_file(path, ec))
    return Status(StatusCode::kCorrupt, "COLMAP database " + path + " is not a file");
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr);
  if (rc != SQLITE_OK) {
    Status status = SqliteError(db, path, "cannot open");
    sqlite3_close(db);
    return status;
  }
  ColmapDatabase database(path, db);
  sqlite3_busy_timeout(db, 5000);
  // The schema query is the first read: a file that is not SQLite fails here.
  std::set<std::string> tables;
  Status status = ForEachRow(db, path, "SELECT name FROM sqlite_master WHERE type = 'table'", "its tables",
                             [&](sqlite3_stmt* stmt) {
                               const unsigned char* name = sqlite3_column_text(stmt, 0);
                               if (name) tables.insert(reinterpret_cast<const char*>(name));
                               return Status::Ok();
                             });
  if (!status.ok()) {
    if (status.code() == StatusCode::kCorrupt)
      return Status(StatusCode::kCorrupt, "COLMAP database " + path + " is not an SQLite database (" +
                                              sqlite3_errmsg(db) + "); recreate it with colmap feature_extractor");
    return status;
  }
  for (const char* table : {"cameras", "images", "keypoints", "matches", "two_view_geometries"})
    if (!tables.count(table))
      return Status(StatusCode::kCorrupt, "COLMAP database " + path + " has no table '" + table +
                                              "': it is not a COLMAP database; recreate it with colmap "
                                              "feature_extractor");
  return database;
}

StatusOr<std::vector<ColmapCamera>> ColmapDatabase::Cameras() const {
  VS_CHECK(db_);
  std::vector<ColmapCamera> cameras;
  Status status = ForEachRow(
      db_.get(), path_, "SELECT camera_id, model, width, height, params, prior_focal_length FROM cameras ORDER BY camera_id",
      "cameras", [&](sqlite3_stmt* stmt) {
        ColmapCamera camera;
        camera.camera_id = static_cast<camera_id_t>(sqlite3_column_int64(stmt, 0));
        camera.model_id = sqlite3_column_int(stmt, 1);
        camera.model = ColmapCameraModelName(camera.model_id);
        camera.width = sqlite3_column_int(stmt, 2);
        camera.height = sqlite3_column_int(stmt, 3);
        camera.prior_focal_length = sqlite3_column_int(stmt, 5) != 0;
        const std::string where = "COLMAP database " + path_ + ": camera " + std::to_string(camera.camera_id);
        if (camera.model.empty())
          return Status(StatusCode::kCorrupt, where + " has unknown model id " + std::to_string(camera.model_id) +
                                                  " (written by a newer COLMAP?)");
        const int bytes = sqlite3_column_bytes(stmt, 4);
        const int expected = 8 * ColmapCameraModelNumParams(camera.model_id);
        if (bytes != expected)
          return Status(StatusCode::kCorrupt, where + " has " + std::to_string(bytes) + " bytes of " + camera.model +
                                                  " parameters, expected " + std::to_string(expected));
        camera.params.resize(expected / 8);
        if (expected > 0) std::memcpy(camera.params.data(), sqlite3_column_blob(stmt, 4), expected);
        cameras.push_back(std::move(camera));
        return Status::Ok();
      });
  if (!status.ok()) return status;
  return cameras;
}

StatusOr<std::vector<ColmapImage>> ColmapDatabase::Images() const {
  VS_CHECK(db_);
  std::vector<ColmapImage> images;
  Status status = ForEachRow(db_.get(), path_, "SELECT image_id, name, camera_id FROM images ORDER BY image_id", "images",
                             [&](sqlite3_stmt* stmt) {
                               ColmapImage image;
                               image.image_id = static_cast<image_id_t>(sqlite3_column_int64(stmt, 0));
                               const unsigned char* name = sqlite3_column_text(stmt, 1);
                               image.name = name ? reinterpret_cast<const char*>(name) : "";
                               image.camera_id = static_cast<camera_id_t>(sqlite3_column_int64(stmt, 2));
                               images.push_back(std::move(image));
                               return Status::Ok();
                             });
  if (!status.ok()) return status;
  return images;
}

StatusOr<std::map<image_id_t, int>> ColmapDatabase::KeypointCounts() const {
  VS_CHECK(db_);
  std::map<image_id_t, int> counts;
  Status status = ForEachRow(db_.get(), path_, "SELECT image_id, rows FROM keypoints", "keypoints", [&](sqlite3_stmt* stmt) {
    counts[static_cast<image_id_t>(sqlite3_column_int64(stmt, 0))] = sqlite3_column_int(stmt, 1);
    return Status::Ok();
  });
  if (!status.ok()) return status;
  return counts;
}

StatusOr<std::vector<ColmapImagePair>> ColmapDatabase::ImagePairs() const {
  VS_CHECK(db_);
  std::map<image_pair_id_t, ColmapImagePair> pairs;
  auto pair_for = [&](sqlite3_stmt* stmt) -> ColmapImagePair& {
    const image_pair_id_t pair_id = static_cast<image_pair_id_t>(sqlite3_column_int64(stmt, 0));
    ColmapImagePair& pair = pairs[pair_id];
    std::tie(pair.image_id1, pair.image_id2) = ColmapPairImages(pair_id);
    return pair;
  };
  VS_RETURN_IF_ERROR(ForEachRow(db_.get(), path_, "SELECT pair_id, rows FROM matches", "matches", [&](sqlite3_stmt* stmt) {
    pair_for(stmt).num_matches = sqlite3_column_int(stmt, 1);
    return Status::Ok();
  }));
  VS_RETURN_IF_ERROR(ForEachRow(db_.get(), path_, "SELECT pair_id, rows, config FROM two_view_geometries",
                                "two-view geometries", [&](sqlite3_stmt* stmt) {
                                  ColmapImagePair& pair = pair_for(stmt);
                                  pair.num_inliers = sqlite3_column_int(stmt, 1);
                                  pair.config = sqlite3_column_int(stmt, 2);
                                  return Status::Ok();
                                }));
  std::vector<ColmapImagePair> out;
  out.reserve(pairs.size());
  for (auto& [id, pair] : pairs) out.push_back(pair);
  return out;
}

}  // namespace viewsphere
