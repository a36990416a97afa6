// The EXIF focal prior and the database reader against the real colmap 3.8:
// three views of a textured plane, tagged with ExifForIntrinsics, go through
// feature_extractor and exhaustive_matcher; the database they write is read back.
#include "recon/sfm/colmap_database.h"

#include <sqlite3.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/exif.h"
#include "capture/intrinsics.h"
#include "recon/sfm/colmap_runner.h"

namespace viewsphere {
namespace {

constexpr int kNumImages = 3;

CameraIntrinsics TrueCamera() {
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 640;
  k.height = 480;
  k.params = {520.123, 520.123, 320, 240};
  return k;
}

class ColmapDatabaseTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char pattern[] = "/tmp/vs_colmap_db_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = new std::string(pattern);
    std::filesystem::create_directory(*dir_ + "/images");
    // A texture SIFT likes (blurred noise plus shapes), seen as a plane from three viewpoints.
    cv::RNG rng(42);
    cv::Mat texture(600, 800, CV_8UC3);
    rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
    cv::GaussianBlur(texture, texture, cv::Size(0, 0), 3);
    for (int i = 0; i < 60; ++i)
      cv::circle(texture, cv::Point(rng.uniform(0, 800), rng.uniform(0, 600)), rng.uniform(5, 40),
                 cv::Scalar(rng.uniform(0, 255), rng.uniform(0, 255), rng.uniform(0, 255)), cv::FILLED);
    const ExifInfo exif = ExifForIntrinsics(TrueCamera());
    for (int i = 0; i < kNumImages; ++i) {
      const double a = 0.06 * i;
      const cv::Matx33d H(std::cos(a), -std::sin(a), -60 + 15.0 * i, std::sin(a), std::cos(a), -50 + 10.0 * i,
                          0.00012 * i, -0.00008 * i, 1);
      cv::Mat view;
      cv::warpPerspective(texture, view, cv::Mat(H), cv::Size(640, 480), cv::INTER_LINEAR, cv::BORDER_REFLECT);
      std::vector<uint8_t> jpeg;
      ASSERT_TRUE(cv::imencode(".jpg", view, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95}));
      ASSERT_TRUE(WriteExifToBuffer(exif, &jpeg, "view.jpg").ok());
      std::ofstream(*dir_ + "/images/" + cv::format("view_%d.jpg", i), std::ios::binary)
          .write(reinterpret_cast<const char*>(jpeg.data()), static_cast<std::streamsize>(jpeg.size()));
    }
    ColmapRunnerOptions options;
    options.log_dir = *dir_ + "/logs";
    options.timeout = std::chrono::seconds(100);
    ColmapRunner runner(options);
    FeatureExtractionOptions extraction;
    extraction.database_path = database_path();
    extraction.image_path = *dir_ + "/images";
    extraction.single_camera = true;
    StatusOr<ColmapRunResult> extracted = runner.Run(FeatureExtractorArgs(extraction));
    ASSERT_TRUE(extracted.ok()) << extracted.status().ToString();
    extraction_wall_s_ = extracted->wall_s;
    ExhaustiveMatchingOptions matching;
    matching.database_path = database_path();
    StatusOr<ColmapRunResult> matched = runner.Run(ExhaustiveMatcherArgs(matching));
    ASSERT_TRUE(matched.ok()) << matched.status().ToString();
  }
  static void TearDownTestSuite() {
    std::filesystem::remove_all(*dir_);
    delete dir_;
    dir_ = nullptr;
  }
  static std::string database_path() { return *dir_ + "/database.db"; }

  void SetUp() override {
    ASSERT_TRUE(std::filesystem::exists(database_path())) << "colmap did not run; see SetUpTestSuite";
  }

  ColmapDatabase OpenDatabase() {
    StatusOr<ColmapDatabase> db = ColmapDatabase::Open(database_path());
    EXPECT_TRUE(db.ok()) << db.status().ToString();
    return std::move(db).value();
  }

  static std::string* dir_;
  static double extraction_wall_s_;
};

std::string* ColmapDatabaseTest::dir_ = nullptr;
double ColmapDatabaseTest::extraction_wall_s_ = 0;

TEST_F(ColmapDatabaseTest, ColmapTakesTheExifFocalExactlyAsItsPrior) {
  ColmapDatabase db = OpenDatabase();
  StatusOr<std::vector<ColmapCamera>> cameras = db.Cameras();
  ASSERT_TRUE(cameras.ok()) << cameras.status().ToString();
  ASSERT_EQ(cameras->size(), 1u);  // single_camera
  const ColmapCamera& camera = cameras->front();
  EXPECT_EQ(camera.camera_id, 1u);
  EXPECT_EQ(camera.model, "SIMPLE_RADIAL");
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.height, 480);
  ASSERT_EQ(camera.params.size(), 4u);
  EXPECT_LT(std::abs(camera.params[0] - 520.123) / 520.123, 1e-6) << camera.params[0];
  EXPECT_TRUE(camera.prior_focal_length);
  EXPECT_EQ(camera.params[1], 320);
  EXPECT_EQ(camera.params[2], 240);
  std::optional<CameraIntrinsics> k = camera.ToIntrinsics();
  ASSERT_TRUE(k.has_value());
  EXPECT_EQ(k->source, "colmap");
  EXPECT_EQ(k->fy(), camera.params[0]);
  EXPECT_GT(extraction_wall_s_, 0.0);
}

TEST_F(ColmapDatabaseTest, ReadsImagesAndKeypoints) {
  ColmapDatabase db = OpenDatabase();
  StatusOr<std::vector<ColmapImage>> images = db.Images();
  ASSERT_TRUE(images.ok()) << images.status().ToString();
  ASSERT_EQ(images->size(), static_cast<size_t>(kNumImages));
  std::set<std::string> names;
  for (const ColmapImage& image : *images) {
    names.insert(image.name);
    EXPECT_EQ(image.camera_id, 1u);
  }
  EXPECT_EQ(names, (std::set<std::string>{"view_0.jpg", "view_1.jpg", "view_2.jpg"}));
  StatusOr<std::map<image_id_t, int>> keypoints = db.KeypointCounts();
  ASSERT_TRUE(keypoints.ok());
  ASSERT_EQ(keypoints->size(), static_cast<size_t>(kNumImages));
  for (const ColmapImage& image : *images) EXPECT_GT(keypoints->at(image.image_id), 200) << image.name;
}

TEST_F(ColmapDatabaseTest, ReadsMatchesAndVerifiedInliersPerPair) {
  ColmapDatabase db = OpenDatabase();
  StatusOr<std::vector<ColmapImagePair>> pairs = db.ImagePairs();
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  ASSERT_EQ(pairs->size(), 3u);  // all pairs of three images
  StatusOr<std::map<image_id_t, int>> keypoints = db.KeypointCounts();
  for (const ColmapImagePair& pair : *pairs) {
    SCOPED_TRACE(std::to_string(pair.image_id1) + "-" + std::to_string(pair.image_id2));
    EXPECT_LT(pair.image_id1, pair.image_id2);
    EXPECT_GT(pair.num_matches, 50);
    EXPECT_GT(pair.num_inliers, 30);
    EXPECT_LE(pair.num_inliers, pair.num_matches);
    EXPECT_LE(pair.num_matches, std::min(keypoints->at(pair.image_id1), keypoints->at(pair.image_id2)));
    EXPECT_NE(pair.config, 0) << ColmapTwoViewConfigName(pair.config);
  }
}

TEST(ColmapPairIdTest, MatchesColmapsEncoding) {
  EXPECT_EQ(ColmapPairId(3, 5), 3ull * 2147483647ull + 5);
  EXPECT_EQ(ColmapPairId(5, 3), ColmapPairId(3, 5));
  const auto [a, b] = ColmapPairImages(ColmapPairId(70000, 12));
  EXPECT_EQ(a, 12u);
  EXPECT_EQ(b, 70000u);
  EXPECT_EQ(ColmapCameraModelName(2), "SIMPLE_RADIAL");
  EXPECT_EQ(ColmapCameraModelId("OPENCV"), 4);
  EXPECT_EQ(ColmapCameraModelNumParams(6), 12);
  EXPECT_EQ(ColmapCameraModelName(99), "");
  EXPECT_EQ(ColmapTwoViewConfigName(4), "planar");
}

class BadDatabaseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/vs_bad_db_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  void Exec(const std::string& path, const char* sql) {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, sql, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    sqlite3_close(db);
  }
  std::string dir_;
};

TEST_F(BadDatabaseTest, MissingAndCorruptDatabasesAreNamed) {
  StatusOr<ColmapDatabase> missing = ColmapDatabase::Open(dir_ + "/none.db");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find(dir_ + "/none.db does not exist"), std::string::npos);

  const std::string text = dir_ + "/text.db";
  std::ofstream(text) << std::string(4096, 'x');
  StatusOr<ColmapDatabase> garbage = ColmapDatabase::Open(text);
  ASSERT_FALSE(garbage.ok());
  EXPECT_EQ(garbage.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(garbage.status().message().find(text + " is not an SQLite database"), std::string::npos)
      << garbage.status().message();

  const std::string other = dir_ + "/other.db";
  Exec(other, "CREATE TABLE notes (id INTEGER)");
  StatusOr<ColmapDatabase> not_colmap = ColmapDatabase::Open(other);
  ASSERT_FALSE(not_colmap.ok());
  EXPECT_EQ(not_colmap.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(not_colmap.status().message().find("has no table 'cameras'"), std::string::npos);

  StatusOr<ColmapDatabase> directory = ColmapDatabase::Open(dir_);
  EXPECT_EQ(directory.status().code(), StatusCode::kCorrupt);
}

TEST_F(BadDatabaseTest, DamagedCameraRowIsCorrupt) {
  const std::string path = dir_ + "/damaged.db";
  Exec(path,
       "CREATE TABLE cameras (camera_id INTEGER PRIMARY KEY, model INTEGER, width INTEGER, height INTEGER, "
       "params BLOB, prior_focal_length INTEGER);"
       "CREATE TABLE images (image_id INTEGER PRIMARY KEY, name TEXT, camera_id INTEGER);"
       "CREATE TABLE keypoints (image_id INTEGER PRIMARY KEY, rows INTEGER, cols INTEGER, data BLOB);"
       "CREATE TABLE matches (pair_id INTEGER PRIMARY KEY, rows INTEGER, cols INTEGER, data BLOB);"
       "CREATE TABLE two_view_geometries (pair_id INTEGER PRIMARY KEY, rows INTEGER, cols INTEGER, data BLOB, "
       "config INTEGER);"
       "INSERT INTO cameras VALUES (1, 1, 640, 480, x'0011223344', 1);");
  StatusOr<ColmapDatabase> db = ColmapDatabase::Open(path);
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  StatusOr<std::vector<ColmapCamera>> cameras = db->Cameras();
  ASSERT_FALSE(cameras.ok());
  EXPECT_EQ(cameras.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(cameras.status().message().find("camera 1 has 5 bytes of PINHOLE parameters, expected 32"),
            std::string::npos)
      << cameras.status().message();
  Exec(path, "UPDATE cameras SET model = 42");
  EXPECT_NE(db->Cameras().status().message().find("unknown model id 42"), std::string::npos);
  // The empty tables read as empty.
  ASSERT_TRUE(db->Images().ok());
  EXPECT_TRUE(db->Images()->empty());
  ASSERT_TRUE(db->ImagePairs().ok());
  EXPECT_TRUE(db->ImagePairs()->empty());
}

}  // namespace
}  // namespace viewsphere
