#include "recon/sfm/colmap_model.h"

#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "recon/sfm/colmap_runner.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;

// A consistent random model: 3 cameras of different models, 6 images, points
// whose tracks and image observations refer to each other.
SparseModel RandomModel(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  SparseModel model;
  const char* names[] = {"SIMPLE_PINHOLE", "PINHOLE", "OPENCV"};
  for (camera_id_t id = 1; id <= 3; ++id) {
    ModelCamera cam;
    cam.camera_id = id;
    cam.intrinsics.model = names[id - 1];
    cam.intrinsics.width = 640 + static_cast<int>(id);
    cam.intrinsics.height = 480;
    cam.intrinsics.params.resize(CameraModelNumParams(cam.intrinsics.model));
    for (double& p : cam.intrinsics.params) p = 300.0 + 100.0 * u(rng);
    model.cameras[id] = cam;
  }
  for (image_id_t id = 1; id <= 6; ++id) {
    ModelImage image;
    image.image_id = id;
    image.camera_id = 1 + id % 3;
    image.name = "shot_" + std::to_string(id) + ".jpg";
    image.cam_from_world = Rigid3d(Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)), Eigen::Vector3d(u(rng), u(rng), u(rng)));
    for (int k = 0; k < 20; ++k) {
      ModelPoint2D p;
      p.xy = Eigen::Vector2d(320 + 300 * u(rng), 240 + 200 * u(rng));
      image.points2D.push_back(p);
    }
    model.images[id] = image;
  }
  for (point3D_id_t id = 1; id <= 15; ++id) {
    ModelPoint3D p;
    p.point3D_id = id;
    p.xyz = Eigen::Vector3d(u(rng), u(rng), u(rng));
    p.rgb[0] = static_cast<uint8_t>(id * 10);
    p.rgb[1] = 7;
    p.rgb[2] = 255;
    p.error = 0.5 + 0.1 * u(rng);
    for (image_id_t img : {image_id_t(1 + id % 6), image_id_t(1 + (id + 2) % 6)}) {
      uint32_t idx = static_cast<uint32_t>(id);  // observation slot id in both images
      model.images[img].points2D[idx].point3D_id = id;
      p.track.push_back({img, idx});
    }
    model.points3D[id] = p;
  }
  return model;
}

void ExpectSameModel(const SparseModel& a, const SparseModel& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, cam] : a.cameras) {
    const ModelCamera& other = b.cameras.at(id);
    EXPECT_EQ(cam.intrinsics.model, other.intrinsics.model);
    EXPECT_EQ(cam.intrinsics.width, other.intrinsics.width);
    ASSERT_EQ(cam.intrinsics.params.size(), other.intrinsics.params.size());
    for (size_t i = 0; i < cam.intrinsics.params.size(); ++i)
      EXPECT_NEAR(cam.intrinsics.params[i], other.intrinsics.params[i], 1e-9);
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, image] : a.images) {
    const ModelImage& other = b.images.at(id);
    EXPECT_EQ(image.name, other.name);
    EXPECT_EQ(image.camera_id, other.camera_id);
    EXPECT_LT((image.cam_from_world.translation - other.cam_from_world.translation).norm(), 1e-9);
    EXPECT_LT(image.cam_from_world.rotation.angularDistance(other.cam_from_world.rotation), 1e-9);
    ASSERT_EQ(image.points2D.size(), other.points2D.size());
    for (size_t i = 0; i < image.points2D.size(); ++i) {
      EXPECT_NEAR(image.points2D[i].xy.x(), other.points2D[i].xy.x(), 1e-9);
      EXPECT_EQ(image.points2D[i].point3D_id, other.points2D[i].point3D_id);
    }
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (const auto& [id, p] : a.points3D) {
    const ModelPoint3D& other = b.points3D.at(id);
    EXPECT_LT((p.xyz - other.xyz).norm(), 1e-9);
    EXPECT_EQ(p.rgb[0], other.rgb[0]);
    EXPECT_NEAR(p.error, other.error, 1e-9);
    ASSERT_EQ(p.track.size(), other.track.size());
    for (size_t i = 0; i < p.track.size(); ++i) {
      EXPECT_EQ(p.track[i].image_id, other.track[i].image_id);
      EXPECT_EQ(p.track[i].point2D_idx, other.track[i].point2D_idx);
    }
  }
}

class ColmapModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("colmap_model_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ColmapModelTest, BinaryAndTextRoundTrip) {
  SparseModel model = RandomModel(7);
  ASSERT_TRUE(model.Validate().ok());
  ASSERT_TRUE(WriteSparseModel(model, (dir_ / "bin").string(), ModelFormat::kBinary).ok());
  ASSERT_TRUE(WriteSparseModel(model, (dir_ / "txt").string(), ModelFormat::kText).ok());
  StatusOr<SparseModel> bin = ReadSparseModel((dir_ / "bin").string());
  ASSERT_TRUE(bin.ok()) << bin.status().ToString();
  ExpectSameModel(model, *bin);
  StatusOr<SparseModel> txt = ReadSparseModel((dir_ / "txt").string());
  ASSERT_TRUE(txt.ok()) << txt.status().ToString();
  ExpectSameModel(model, *txt);
  EXPECT_TRUE(txt->Validate().ok());
}

// The real colmap reads what we write, and we read what it writes.
TEST_F(ColmapModelTest, ColmapModelConverterAgrees) {
  SparseModel model = RandomModel(11);
  ASSERT_TRUE(WriteSparseModel(model, (dir_ / "ours_bin").string(), ModelFormat::kBinary).ok());
  ASSERT_TRUE(WriteSparseModel(model, (dir_ / "ours_txt").string(), ModelFormat::kText).ok());
  fs::create_directories(dir_ / "colmap_txt");
  fs::create_directories(dir_ / "colmap_bin");
  ColmapRunner runner{ColmapRunnerOptions{}};
  StatusOr<ColmapRunResult> to_txt =
      runner.Run({"model_converter", "--input_path", (dir_ / "ours_bin").string(), "--output_path",
                  (dir_ / "colmap_txt").string(), "--output_type", "TXT"});
  ASSERT_TRUE(to_txt.ok()) << to_txt.status().ToString();
  StatusOr<ColmapRunResult> to_bin =
      runner.Run({"model_converter", "--input_path", (dir_ / "ours_txt").string(), "--output_path",
                  (dir_ / "colmap_bin").string(), "--output_type", "BIN"});
  ASSERT_TRUE(to_bin.ok()) << to_bin.status().ToString();
  StatusOr<SparseModel> from_txt = ReadSparseModel((dir_ / "colmap_txt").string());
  ASSERT_TRUE(from_txt.ok()) << from_txt.status().ToString();
  ExpectSameModel(model, *from_txt);
  StatusOr<SparseModel> from_bin = ReadSparseModel((dir_ / "colmap_bin").string());
  ASSERT_TRUE(from_bin.ok()) << from_bin.status().ToString();
  ExpectSameModel(model, *from_bin);
}

TEST_F(ColmapModelTest, DamagedFilesAreNamed) {
  SparseModel model = RandomModel(3);
  const std::string bin = (dir_ / "bin").string();
  ASSERT_TRUE(WriteSparseModel(model, bin, ModelFormat::kBinary).ok());
  fs::resize_file(bin + "/images.bin", fs::file_size(bin + "/images.bin") / 2);
  StatusOr<SparseModel> read = ReadSparseModel(bin);
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(read.status().message().find("images.bin"), std::string::npos);

  ASSERT_TRUE(WriteSparseModel(model, bin, ModelFormat::kBinary).ok());
  fs::remove(bin + "/points3D.bin");
  read = ReadSparseModel(bin);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("points3D.bin"), std::string::npos);

  read = ReadSparseModel((dir_ / "nothing").string());
  EXPECT_EQ(read.status().code(), StatusCode::kNotFound);

  const std::string txt = (dir_ / "txt").string();
  ASSERT_TRUE(WriteSparseModel(model, txt, ModelFormat::kText).ok());
  std::ofstream(txt + "/cameras.txt", std::ios::app) << "9 NOT_A_MODEL 10 10 1 2 3\n";
  read = ReadSparseModel(txt);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("NOT_A_MODEL"), std::string::npos);
}

// Image names are paths below the session's image folders: the readers refuse
// names that would lead a consumer (dense, export, measure, mesh) outside it.
TEST_F(ColmapModelTest, ImageNamesThatEscapeTheSessionAreRefused) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"../../x.jpg", "'..'"},
      {"shots/../../x.jpg", "'..'"},
      {"..", "'..'"},
      {"/abs/x.jpg", "absolute"},
      {"", "empty"},
      {std::string("a\0b.jpg", 7), "NUL"},
      {"a\nb.jpg", "control character"},
  };
  int k = 0;
  for (const auto& [name, why] : cases) {
    for (ModelFormat format : {ModelFormat::kBinary, ModelFormat::kText}) {
      // A NUL ends a binary name (the rest would be misread); newlines end a text line.
      if (format == ModelFormat::kBinary && name.find('\0') != std::string::npos) continue;
      if (format == ModelFormat::kText && name.find('\n') != std::string::npos) continue;
      SparseModel model = RandomModel(7);
      model.images.at(4).name = name;
      const std::string dir = (dir_ / ("names" + std::to_string(k++))).string();
      ASSERT_TRUE(WriteSparseModel(model, dir, format).ok());
      StatusOr<SparseModel> read = ReadSparseModel(dir);
      const std::string file = dir + (format == ModelFormat::kBinary ? "/images.bin" : "/images.txt");
      ASSERT_FALSE(read.ok()) << "name '" << name << "' was accepted from " << file;
      EXPECT_EQ(read.status().code(), StatusCode::kCorrupt) << read.status().ToString();
      const std::string& message = read.status().message();
      EXPECT_NE(message.find(file), std::string::npos) << message;
      EXPECT_NE(message.find("image 4"), std::string::npos) << message;
      EXPECT_NE(message.find(why), std::string::npos) << message;
      EXPECT_EQ(message.find('\0'), std::string::npos) << "the message carries the raw NUL";
    }
  }
  // Names in sub-folders, with spaces or dots, are fine.
  SparseModel model = RandomModel(7);
  model.images.at(1).name = "left/0001.jpg";
  model.images.at(2).name = "a b..c.jpg";
  model.images.at(3).name = "./0003.jpg";
  for (ModelFormat format : {ModelFormat::kBinary, ModelFormat::kText}) {
    const std::string dir = (dir_ / ("good" + std::to_string(k++))).string();
    ASSERT_TRUE(WriteSparseModel(model, dir, format).ok());
    StatusOr<SparseModel> read = ReadSparseModel(dir);
    ASSERT_TRUE(read.ok()) << read.status().ToString();
    EXPECT_EQ(read->images.at(1).name, "left/0001.jpg");
    EXPECT_EQ(read->images.at(2).name, "a b..c.jpg");
  }
}

TEST_F(ColmapModelTest, ValidateFindsBrokenTracks) {
  SparseModel model = RandomModel(5);
  model.points3D.begin()->second.track[0].point2D_idx = 19;  // slot that does not refer back
  Status status = model.Validate();
  EXPECT_EQ(status.code(), StatusCode::kCorrupt);
  EXPECT_NE(status.message().find("disagrees"), std::string::npos);
}

}  // namespace
}  // namespace viewsphere
