// Exports of a synthetic session read back by their real clients: colmap
// model_converter (COLMAP), Open3D (PLY, OBJ, glTF/GLB), a JSON parser
// (nerfstudio's transforms.json); bad inputs; the CLI end to end.
#include "recon/measure/export.h"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>
#include <opencv2/imgcodecs.hpp>

#include "fixtures/synthetic_session.h"
#include "recon/sfm/colmap_database.h"
#include "recon/sfm/colmap_runner.h"
#include "recon/measure/measure.h"
#include "tests/e2e_util.h"
#include "tests/export_readers_test_util.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using viewsphere_test::FilesBelow;
using viewsphere_test::KhronosValidate;

// measure and export of these small sessions take seconds: generous for slow machines.
const viewsphere_test::RunOptions kCliRun = viewsphere_test::WithTimeout(90);

// Runs viewsphere with `args`, returns its exit code and stdout (with stderr
// too when `options` merge them).
int RunViewsphere(const std::vector<std::string>& args, std::string* output = nullptr,
                  const viewsphere_test::RunOptions& options = kCliRun) {
  const viewsphere_test::RunResult r = viewsphere_test::RunViewsphere(args, options);
  if (output) *output = r.out;
  return r.exit_code;
}

class ExportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string((fs::temp_directory_path() / ("vs_export_" + std::to_string(::getpid()))).string());
    fs::remove_all(*dir_);
    SyntheticSessionOptions options = SmallSessionOptions(256, 192, 230.0, 6, 3, 1000);
    auto session = MakeDefaultSyntheticSession(*dir_, options);
    ASSERT_TRUE(session.ok()) << session.status().ToString();
    world_ = session->world.release();
    truth_ = new SyntheticSessionTruth(session->truth);
    // measure.json with the true scale, as `viewsphere measure` writes it.
    std::ofstream(*dir_ + "/measure.json") << nlohmann::json{{"scale_m_per_unit", 1.0 / truth_->model_from_world.scale},
                                                             {"scale_source", "reference"},
                                                             {"relative_uncertainty", 0.001}}
                                                  .dump();
    model_ = new SparseModel(*ReadSparseModel(*dir_ + "/model"));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete model_;
    delete truth_;
    delete world_;
    delete dir_;
  }
  // A small coloured mesh in SESSION/mesh/mesh.ply (model coordinates).
  static open3d::geometry::TriangleMesh WriteMesh() {
    auto sphere = open3d::geometry::TriangleMesh::CreateSphere(0.02, 12);
    sphere->vertex_colors_.assign(sphere->vertices_.size(), Eigen::Vector3d(0.8, 0.2, 0.1));
    sphere->ComputeVertexNormals();
    fs::create_directories(*dir_ + "/mesh");
    EXPECT_TRUE(open3d::io::WriteTriangleMesh(*dir_ + "/mesh/mesh.ply", *sphere));
    return *sphere;
  }
  static double Scale() { return 1.0 / truth_->model_from_world.scale; }
  static std::string* dir_;
  static SyntheticWorld* world_;
  static SyntheticSessionTruth* truth_;
  static SparseModel* model_;
};
std::string* ExportTest::dir_ = nullptr;
SyntheticWorld* ExportTest::world_ = nullptr;
SyntheticSessionTruth* ExportTest::truth_ = nullptr;
SparseModel* ExportTest::model_ = nullptr;

TEST_F(ExportTest, ColmapExportIsMetricAndReadByColmap) {
  ExportOptions options;
  options.format = ExportFormat::kColmap;
  StatusOr<ExportResult> r = ExportSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->metric);
  EXPECT_EQ(r->out_dir, *dir_ + "/export/colmap");
  for (const char* sub : {"bin", "txt"}) {
    StatusOr<SparseModel> back = ReadSparseModel(r->out_dir + "/" + sub);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    ASSERT_EQ(back->images.size(), model_->images.size());
    ASSERT_EQ(back->points3D.size(), model_->points3D.size());
    for (const auto& [id, image] : back->images) {
      // Metric camera centres: the model's times the scale, equal to the truth in metres up to the gauge.
      const Eigen::Vector3d expected = Scale() * CameraCenter(model_->images.at(id).cam_from_world);
      EXPECT_NEAR((CameraCenter(image.cam_from_world) - expected).norm(), 0.0, 1e-6) << sub << " " << image.name;
    }
  }
  // Distances are metric: first to second camera centre equals the truth.
  const StatusOr<SparseModel> exported = ReadSparseModel(r->out_dir + "/bin");
  const auto& images = exported->images;
  const double d = (CameraCenter(images.at(1).cam_from_world) - CameraCenter(images.at(2).cam_from_world)).norm();
  EXPECT_NEAR(d, (CameraCenter(truth_->cam_from_world[0]) - CameraCenter(truth_->cam_from_world[1])).norm(), 1e-6);

  ColmapRunnerOptions runner_options;
  runner_options.timeout = std::chrono::seconds(60);
  ColmapRunner runner(runner_options);
  const std::string converted = *dir_ + "/converted";
  fs::create_directories(converted);
  for (const char* sub : {"bin", "txt"}) {
    StatusOr<ColmapRunResult> run = runner.Run({"model_converter", "--input_path", r->out_dir + "/" + sub,
                                                "--output_path", converted, "--output_type", "TXT"});
    ASSERT_TRUE(run.ok()) << run.status().ToString();
    StatusOr<SparseModel> back = ReadSparseModel(converted);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->images.size(), model_->images.size());
    EXPECT_EQ(back->points3D.size(), model_->points3D.size());
  }
  // colmap's own converter both ways and its analyzer report the model's counts.
  viewsphere_test::ExpectColmapReadsExport(r->out_dir, *model_, *dir_ + "/colmap_readers");
}

TEST_F(ExportTest, ColmapMissingIsUnavailable) {
  ExportOptions options;
  options.format = ExportFormat::kColmap;
  options.out_dir = *dir_ + "/export/colmap_verify";
  options.verify_with_colmap = true;
  options.colmap.binary = "/nonexistent/colmap";
  const Status s = ExportSession(*dir_, options).status();
  EXPECT_EQ(s.code(), StatusCode::kUnavailable) << s.ToString();
  EXPECT_NE(s.message().find("colmap"), std::string::npos);
  // The export itself was written before the check.
  EXPECT_TRUE(fs::exists(options.out_dir + "/bin/images.bin"));
  options.colmap.binary.clear();
  StatusOr<ExportResult> verified = ExportSession(*dir_, options);
  EXPECT_TRUE(verified.ok()) << verified.status().ToString();
}

TEST_F(ExportTest, PlyObjGltfReadBackByOpen3d) {
  const open3d::geometry::TriangleMesh mesh = WriteMesh();
  ExportOptions options;
  options.format = ExportFormat::kPly;
  StatusOr<ExportResult> ply = ExportSession(*dir_, options);
  ASSERT_TRUE(ply.ok()) << ply.status().ToString();
  open3d::geometry::PointCloud cloud;
  ASSERT_TRUE(open3d::io::ReadPointCloud(ply->out_dir + "/cloud.ply", cloud));
  EXPECT_EQ(cloud.points_.size(), model_->points3D.size());
  EXPECT_TRUE(cloud.HasColors());
  const ModelPoint3D& first = model_->points3D.begin()->second;
  double nearest = 1e9;
  for (const Eigen::Vector3d& p : cloud.points_) nearest = std::min(nearest, (p - Scale() * first.xyz).norm());
  EXPECT_LT(nearest, 1e-5);  // float precision at metre scale

  open3d::geometry::TriangleMesh back;
  ASSERT_TRUE(open3d::io::ReadTriangleMesh(ply->out_dir + "/mesh.ply", back));
  EXPECT_EQ(back.vertices_.size(), mesh.vertices_.size());
  EXPECT_EQ(back.triangles_.size(), mesh.triangles_.size());
  EXPECT_NEAR((back.vertices_[0] - Scale() * mesh.vertices_[0]).norm(), 0.0, 1e-5);

  options.format = ExportFormat::kObj;
  StatusOr<ExportResult> obj = ExportSession(*dir_, options);
  ASSERT_TRUE(obj.ok()) << obj.status().ToString();
  open3d::geometry::TriangleMesh obj_back;
  ASSERT_TRUE(open3d::io::ReadTriangleMesh(obj->out_dir + "/mesh.obj", obj_back));
  EXPECT_EQ(obj_back.triangles_.size(), mesh.triangles_.size());
  EXPECT_EQ(obj_back.vertices_.size(), mesh.vertices_.size());
  // Colours survive in every mesh and cloud format.
  viewsphere_test::ExpectOpen3dReadsCloud(ply->out_dir + "/cloud.ply", model_->points3D.size());
  viewsphere_test::ExpectOpen3dReadsMesh(ply->out_dir + "/mesh.ply", mesh.vertices_.size(), mesh.triangles_.size());
  viewsphere_test::ExpectOpen3dReadsMesh(obj->out_dir + "/mesh.obj", mesh.vertices_.size(), mesh.triangles_.size());

  options.format = ExportFormat::kGltf;
  StatusOr<ExportResult> gltf = ExportSession(*dir_, options);
  ASSERT_TRUE(gltf.ok()) << gltf.status().ToString();
  open3d::geometry::TriangleMesh g;
  ASSERT_TRUE(open3d::io::ReadTriangleMesh(gltf->out_dir + "/mesh.gltf", g));
  EXPECT_EQ(g.triangles_.size(), mesh.triangles_.size());
  EXPECT_EQ(g.vertices_.size(), mesh.vertices_.size());
  EXPECT_TRUE(g.HasVertexColors());
  // Open3D 0.16 cannot read .glb back (its ASSIMP importer), so the binary
  // container is checked against the glTF 2.0 spec: header, JSON chunk, counts.
  std::ifstream glb(gltf->out_dir + "/mesh.glb", std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(glb)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 20u);
  uint32_t header[5];
  std::memcpy(header, bytes.data(), sizeof(header));
  EXPECT_EQ(header[0], 0x46546C67u);  // "glTF"
  EXPECT_EQ(header[1], 2u);
  EXPECT_EQ(header[2], bytes.size());
  EXPECT_EQ(header[4], 0x4E4F534Au);  // "JSON"
  const nlohmann::json gj = nlohmann::json::parse(std::string(bytes.data() + 20, header[3]));
  const nlohmann::json& primitive = gj.at("meshes").at(0).at("primitives").at(0);
  const nlohmann::json& accessors = gj.at("accessors");
  EXPECT_EQ(accessors.at(primitive.at("attributes").at("POSITION").get<int>()).at("count").get<size_t>(),
            mesh.vertices_.size());
  EXPECT_EQ(accessors.at(primitive.at("indices").get<int>()).at("count").get<size_t>(), 3 * mesh.triangles_.size());
  fs::remove_all(*dir_ + "/mesh");
}

// The mesh and the dense cloud go through the PLY header check: a header
// claiming billions of elements is refused before anything is allocated.
TEST_F(ExportTest, PlyHeadersClaimingBillionsOfElementsAreRefused) {
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  fs::create_directories(*dir_ + "/mesh");
  std::ofstream(*dir_ + "/mesh/mesh.ply", std::ios::binary)
      << "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz +
             "element face 4000000000\nproperty list uchar int vertex_indices\nend_header\n"
      << std::string(36 + 13, '\0');
  ExportOptions options;
  options.format = ExportFormat::kGltf;
  options.out_dir = *dir_ + "/export/huge";
  Status s = ExportSession(*dir_, options).status();
  EXPECT_EQ(s.code(), StatusCode::kCorrupt) << s.ToString();
  EXPECT_NE(s.message().find(*dir_ + "/mesh/mesh.ply"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("4000000000 face"), std::string::npos) << s.message();
  fs::remove_all(*dir_ + "/mesh");

  fs::create_directories(*dir_ + "/dense");
  std::ofstream(*dir_ + "/dense/fused.ply", std::ios::binary)
      << "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n" + xyz + "end_header\n"
      << std::string(36, '\0');
  options.format = ExportFormat::kPly;
  s = ExportSession(*dir_, options).status();
  EXPECT_EQ(s.code(), StatusCode::kCorrupt) << s.ToString();
  EXPECT_NE(s.message().find(*dir_ + "/dense/fused.ply"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("4000000000 vertex"), std::string::npos) << s.message();
  fs::remove_all(*dir_ + "/dense");
}

TEST_F(ExportTest, MeshFormatsWithoutAMeshSayToRunMesh) {
  fs::remove_all(*dir_ + "/mesh");
  ExportOptions options;
  options.format = ExportFormat::kGltf;
  const Status s = ExportSession(*dir_, options).status();
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(s.message().find("viewsphere mesh"), std::string::npos) << s.message();
}

TEST_F(ExportTest, NerfstudioTransformsMatchTheModel) {
  ExportOptions options;
  options.format = ExportFormat::kNerfstudio;
  StatusOr<ExportResult> r = ExportSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::ifstream in(r->out_dir + "/transforms.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  const CameraIntrinsics& k = model_->cameras.begin()->second.intrinsics;
  EXPECT_EQ(j.at("camera_model"), "OPENCV");
  EXPECT_DOUBLE_EQ(j.at("fl_x").get<double>(), k.fx());
  EXPECT_DOUBLE_EQ(j.at("cy").get<double>(), k.cy());
  EXPECT_EQ(j.at("w").get<int>(), k.width);
  EXPECT_EQ(j.at("h").get<int>(), k.height);
  EXPECT_EQ(j.at("k1").get<double>(), 0.0);
  EXPECT_EQ(j.at("ply_file_path"), "sparse_pc.ply");
  ASSERT_EQ(j.at("frames").size(), model_->images.size());
  for (const nlohmann::json& frame : j.at("frames")) {
    const std::string file = frame.at("file_path").get<std::string>();
    EXPECT_TRUE(fs::is_regular_file(r->out_dir + "/" + file)) << file;
    const ModelImage* image = model_->FindImageByName(fs::path(file).filename().string());
    ASSERT_NE(image, nullptr) << file;
    Eigen::Matrix4d c2w;
    for (int row = 0; row < 4; ++row)
      for (int col = 0; col < 4; ++col) c2w(row, col) = frame.at("transform_matrix").at(row).at(col).get<double>();
    EXPECT_NEAR((c2w.topRightCorner<3, 1>() - Scale() * CameraCenter(image->cam_from_world)).norm(), 0.0, 1e-9);
    // OpenGL convention: the camera looks along its -z, its +y is the image's up.
    EXPECT_NEAR((-c2w.block<3, 1>(0, 2) - ViewingDirection(image->cam_from_world)).norm(), 0.0, 1e-9);
    EXPECT_NEAR((c2w.block<3, 1>(0, 1) - CameraUp(image->cam_from_world)).norm(), 0.0, 1e-9);
    EXPECT_NEAR(c2w.row(3).norm(), 1.0, 1e-12);
  }
  // Every field nerfstudio's dataparser reads, and its rays through the model's points.
  ExportTransform metric;
  metric.scale = Scale();
  viewsphere_test::ExpectNerfstudioMatchesModel(r->out_dir, *model_, metric);
  open3d::geometry::PointCloud sparse;
  ASSERT_TRUE(open3d::io::ReadPointCloud(r->out_dir + "/sparse_pc.ply", sparse));
  EXPECT_EQ(sparse.points_.size(), model_->points3D.size());

  // In the object frame the object centre is the origin and z is up.
  options.object_frame = true;
  options.link_images = true;
  options.out_dir = *dir_ + "/export/ns_object";
  StatusOr<ExportResult> object = ExportSession(*dir_, options);
  ASSERT_TRUE(object.ok()) << object.status().ToString();
  EXPECT_TRUE(fs::is_symlink(options.out_dir + "/images/" + truth_->image_names[0]));
  // Cameras and points moved together: the rays still meet the observations.
  viewsphere_test::ExpectNerfstudioMatchesModel(options.out_dir, *model_, object->transform);
  std::ifstream in2(options.out_dir + "/transforms.json");
  const nlohmann::json j2 = nlohmann::json::parse(in2);
  // The first ring view is at elevation 20 degrees, distance camera_distance_m, from the object centre.
  const nlohmann::json& t = j2.at("frames").at(0).at("transform_matrix");
  const Eigen::Vector3d c(t[0][3].get<double>(), t[1][3].get<double>(), t[2][3].get<double>());
  EXPECT_NEAR(c.norm(), truth_->camera_distance_m, 1e-6);
  EXPECT_NEAR(c.z(), truth_->camera_distance_m * std::sin(20.0 * 3.14159265358979 / 180.0), 1e-6);
}

TEST_F(ExportTest, ModelUnitsWithoutMeasureAndCorruptMeasure) {
  const std::string saved = *dir_ + "/measure.json";
  fs::rename(saved, saved + ".keep");
  ExportOptions options;
  options.format = ExportFormat::kColmap;
  options.out_dir = *dir_ + "/export/units";
  StatusOr<ExportResult> r = ExportSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->metric);
  ASSERT_FALSE(r->notes.empty());
  EXPECT_NE(r->notes[0].find("viewsphere measure"), std::string::npos);
  std::ofstream(saved) << "{ not json";
  EXPECT_EQ(ExportSession(*dir_, options).status().code(), StatusCode::kCorrupt);
  fs::rename(saved + ".keep", saved);
}

TEST_F(ExportTest, StaleMeasureIsNoted) {
  const fs::path measure = *dir_ + "/measure.json";
  const auto saved = fs::last_write_time(measure);
  fs::last_write_time(measure, fs::last_write_time(*dir_ + "/model/images.bin") - std::chrono::hours(1));
  ExportOptions options;
  options.format = ExportFormat::kColmap;
  options.out_dir = *dir_ + "/export/stale";
  StatusOr<ExportResult> r = ExportSession(*dir_, options);
  fs::last_write_time(measure, saved);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->metric);
  ASSERT_FALSE(r->notes.empty());
  EXPECT_NE(r->notes[0].find("older than the model"), std::string::npos) << r->notes[0];
}

TEST(ExportBadInputTest, NoModelAndUnknownFormat) {
  const Status s = ExportSession("/nonexistent/session", ExportOptions()).status();
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(ParseExportFormat("fbx").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(*ParseExportFormat("gltf"), ExportFormat::kGltf);
}

TEST_F(ExportTest, CommandLineEndToEnd) {
  ASSERT_TRUE(fs::exists(VIEWSPHERE_EXE)) << "build the viewsphere target first: " << VIEWSPHERE_EXE;
  const std::string& session = *dir_;
  const double true_mm =
      1000.0 * (CameraCenter(truth_->cam_from_world[0]) - CameraCenter(truth_->cam_from_world[3])).norm();
  std::string out;
  ASSERT_EQ(RunViewsphere({"measure", session, "--json", "--reference-mm", std::to_string(true_mm), "--between",
                           truth_->image_names[0], truth_->image_names[3]},
                          &out),
            0)
      << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_EQ(j.at("scale_source").get<std::string>().rfind("reference", 0), 0u);
  EXPECT_NEAR(j.at("scale_m_per_unit").get<double>(), Scale(), 1e-4 * Scale());
  EXPECT_NEAR(j.at("dimensions_mm").at("height").get<double>(), truth_->object_dimensions_mm.z(),
              0.05 * truth_->object_dimensions_mm.z());
  std::ifstream saved(*dir_ + "/measure.json");
  EXPECT_EQ(nlohmann::json::parse(saved).at("scale_m_per_unit"), j.at("scale_m_per_unit"));

  EXPECT_EQ(RunViewsphere({"export", session, "--format", "nerfstudio", "--out", *dir_ + "/e2e_ns"}), 0);
  EXPECT_TRUE(fs::is_regular_file(*dir_ + "/e2e_ns/transforms.json"));
  // Exit codes: no scale when required 1, missing session 3, no mesh 3, bad option 2 (CLI11: 105 -> ReportError not used).
  EXPECT_EQ(RunViewsphere({"measure", session, "--no-exif", "--require-scale"}), 1);
  EXPECT_EQ(RunViewsphere({"measure", "/nonexistent/session"}), 3);
  EXPECT_EQ(RunViewsphere({"export", session, "--format", "obj"}), 3);
  EXPECT_EQ(RunViewsphere({"measure", session, "--reference-mm", "100"}), 2);
  EXPECT_NE(RunViewsphere({"export", session, "--format", "fbx"}), 0);
}

// ROOT/session: two 64x48 images in images/, a two-image model whose camera
// is `camera_model` (COLMAP's parameter count, a plausible pinhole part) and
// whose second image is called `second_name`.
std::string TinySession(const fs::path& root, const std::string& camera_model, const std::string& second_name = "") {
  const fs::path session = root / "session";
  fs::create_directories(session / "images");
  SparseModel model;
  CameraIntrinsics k;
  k.model = camera_model;
  k.width = 64;
  k.height = 48;
  const int num_params = ColmapCameraModelNumParams(ColmapCameraModelId(camera_model));
  EXPECT_GT(num_params, 0) << camera_model;
  k.params.assign(num_params, 0.0);
  const bool single_focal = camera_model.rfind("SIMPLE", 0) == 0 || camera_model == "RADIAL" ||
                            camera_model == "RADIAL_FISHEYE";
  const std::vector<double> pinhole = single_focal ? std::vector<double>{60, 32, 24} : std::vector<double>{60, 60, 32, 24};
  for (size_t i = 0; i < pinhole.size() && i < k.params.size(); ++i) k.params[i] = pinhole[i];
  model.cameras[1] = ModelCamera{1, k};
  for (int i = 0; i < 2; ++i) {
    ModelImage image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = "img" + std::to_string(i) + ".png";
    if (i == 1 && !second_name.empty()) image.name = second_name;
    image.cam_from_world = LookAt(Eigen::Vector3d(0.3 * i, 0.0, -2.0), Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitY());
    model.images[image.image_id] = image;
    cv::imwrite((session / "images" / ("img" + std::to_string(i) + ".png")).string(),
                cv::Mat(48, 64, CV_8UC3, cv::Scalar(20, 90, 200)));
  }
  for (int i = 0; i < 4; ++i) {
    ModelPoint3D p;
    p.point3D_id = i + 1;
    p.xyz = Eigen::Vector3d(0.1 * i, 0.05 * i, 0.0);
    model.points3D[p.point3D_id] = p;
  }
  EXPECT_TRUE(WriteSparseModel(model, (session / "model").string(), ModelFormat::kBinary).ok());
  return session.string();
}

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("vs_export_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A model whose image name leads outside the session is refused with the
// model file and the name; nothing outside the session is written or removed.
TEST(ExportBadInputTest, ImageNamesOutsideTheSessionAreRefused) {
  const fs::path root = FreshDir("escape");
  for (const std::string& name : {(root / "victim.png").string(), std::string("../../victim.png")}) {
    // The victim: a file next to the session that the bad name points at.
    cv::imwrite((root / "victim.png").string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3)));
    const std::string session = TinySession(root, "PINHOLE", name);
    const std::set<std::string> before = FilesBelow(root);
    const std::set<std::string> session_before = FilesBelow(session);
    std::string out;
    const int code = RunViewsphere({"export", session, "--format", "nerfstudio", "--out", (root / "out").string()},
                                   &out, viewsphere_test::WithTimeout(90).MergeOutput());
    EXPECT_EQ(code, 4) << out;  // kCorrupt
    EXPECT_NE(out.find(session + "/model/images.bin"), std::string::npos) << out;
    EXPECT_NE(out.find("image 2 '" + name + "'"), std::string::npos) << out;
    EXPECT_TRUE(fs::is_regular_file(root / "victim.png")) << "export removed " << (root / "victim.png") << ": " << out;
    // The only new file is the session's lock, which export takes (and leaves, as the recorder does).
    std::set<std::string> after = FilesBelow(root);
    after.erase("session/.lock");
    EXPECT_EQ(after, before) << out;
    // The library call says the same (and writes nothing either).
    ExportOptions options;
    options.format = ExportFormat::kNerfstudio;
    options.out_dir = (root / "out2").string();
    const Status s = ExportSession(session, options).status();
    EXPECT_EQ(s.code(), StatusCode::kCorrupt) << s.ToString();
    EXPECT_NE(s.message().find("image 2 '" + name + "'"), std::string::npos) << s.message();
    EXPECT_FALSE(fs::exists(root / "out2"));
    std::set<std::string> session_after = FilesBelow(session);
    session_after.erase(".lock");
    EXPECT_EQ(session_after, session_before);
    fs::remove_all(session);
  }
  fs::remove_all(root);
}

// Camera models the export/measure code cannot use are refused up front with
// a Status that says what to do, never a failed check (abort).
TEST(ExportBadInputTest, UnsupportedCameraModelsAreRefusedNotAborted) {
  const viewsphere_test::RunOptions merged = viewsphere_test::WithTimeout(90).MergeOutput();
  for (const std::string model : {"FULL_OPENCV", "FOV", "THIN_PRISM_FISHEYE", "OPENCV_FISHEYE"}) {
    const fs::path root = FreshDir("camera");
    const std::string session = TinySession(root, model);
    std::string out;
    int code = RunViewsphere({"export", session, "--format", "nerfstudio"}, &out, merged);
    EXPECT_EQ(code, 1) << out;  // kUnsupported; -1 is a crash
    EXPECT_NE(out.find(session + "/model/cameras.bin: camera 1 uses model " + model), std::string::npos) << out;
    EXPECT_NE(out.find("nerfstudio export supports SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL and OPENCV"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("colmap image_undistorter"), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(session + "/export/nerfstudio/transforms.json"));

    code = RunViewsphere({"measure", session}, &out, merged);
    EXPECT_EQ(code, 1) << out;
    EXPECT_NE(out.find("camera 1 uses model " + model), std::string::npos) << out;
    EXPECT_NE(out.find("colmap image_undistorter"), std::string::npos) << out;

    // The COLMAP export does not look inside the cameras: any model is fine.
    ExportOptions options;
    options.format = ExportFormat::kColmap;
    StatusOr<ExportResult> colmap = ExportSession(session, options);
    ASSERT_TRUE(colmap.ok()) << colmap.status().ToString();
    StatusOr<SparseModel> back = ReadSparseModel(colmap->out_dir + "/bin");
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->cameras.at(1).intrinsics.model, model);
    fs::remove_all(root);
  }
}

TEST_F(ExportTest, GltfAndGlbPassTheKhronosValidator) {
  // A mesh with more than 65536 vertices (32-bit indices) and one with fewer.
  for (int resolution : {12, 190}) {
    auto sphere = open3d::geometry::TriangleMesh::CreateSphere(0.02, resolution);
    sphere->vertex_colors_.assign(sphere->vertices_.size(), Eigen::Vector3d(0.8, 0.2, 0.1));
    sphere->ComputeVertexNormals();
    fs::create_directories(*dir_ + "/mesh");
    ASSERT_TRUE(open3d::io::WriteTriangleMesh(*dir_ + "/mesh/mesh.ply", *sphere));
    ExportOptions options;
    options.format = ExportFormat::kGltf;
    options.out_dir = *dir_ + "/export/gltf_" + std::to_string(resolution);
    StatusOr<ExportResult> r = ExportSession(*dir_, options);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    for (const char* file : {"mesh.gltf", "mesh.glb"}) {
      const nlohmann::json report = KhronosValidate(r->out_dir + "/" + file);
      ASSERT_TRUE(report.is_object()) << file;
      const nlohmann::json& issues = report.at("issues");
      EXPECT_EQ(issues.at("numErrors").get<int>(), 0) << file << ":\n" << issues.dump(2);
      EXPECT_EQ(issues.at("numWarnings").get<int>(), 0) << file << ":\n" << issues.dump(2);
      EXPECT_EQ(report.at("info").at("totalTriangleCount").get<size_t>(), sphere->triangles_.size()) << file;
      EXPECT_EQ(report.at("info").at("totalVertexCount").get<size_t>(), sphere->vertices_.size()) << file;
    }
    // A GLB's buffer 0 is its BIN chunk: no uri.
    std::ifstream glb(r->out_dir + "/mesh.glb", std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(glb)), std::istreambuf_iterator<char>());
    ASSERT_GT(bytes.size(), 20u);
    uint32_t header[5];
    std::memcpy(header, bytes.data(), sizeof(header));
    const nlohmann::json gj = nlohmann::json::parse(std::string(bytes.data() + 20, header[3]));
    EXPECT_FALSE(gj.at("buffers").at(0).contains("uri")) << gj.at("buffers").dump();
    // Open3D still reads the .gltf back.
    open3d::geometry::TriangleMesh g;
    ASSERT_TRUE(open3d::io::ReadTriangleMesh(r->out_dir + "/mesh.gltf", g));
    EXPECT_EQ(g.triangles_.size(), sphere->triangles_.size());
    EXPECT_EQ(g.vertices_.size(), sphere->vertices_.size());
    EXPECT_TRUE(g.HasVertexColors());
    EXPECT_NEAR((g.vertices_[5] - Scale() * sphere->vertices_[5]).norm(), 0.0, 1e-6);
  }
  fs::remove_all(*dir_ + "/mesh");
}

}  // namespace
}  // namespace viewsphere
