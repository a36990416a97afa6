// Exports of a synthetic session read back by their real clients: colmap
// model_converter (COLMAP), Open3D (PLY, OBJ, glTF/GLB), a JSON parser
// (nerfstudio's transforms.json); bad inputs; the CLI end to end.
#include "recon/measure/export.h"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>
#include <sys/wait.h>

#include "fixtures/synthetic_session.h"
#include "recon/sfm/colmap_runner.h"
#include "recon/measure/measure.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

// Runs a shell command line, returns its exit code and stdout.
int RunCommand(const std::string& command, std::string* output = nullptr) {
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return -1;
  char buf[4096];
  std::string out;
  while (size_t n = fread(buf, 1, sizeof(buf), pipe)) out.append(buf, n);
  const int status = pclose(pipe);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

class ExportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string((fs::temp_directory_path() / ("vs_export_" + std::to_string(::getpid()))).string());
    fs::remove_all(*dir_);
    world_ = new SyntheticWorld(SyntheticSceneOptions());
    auto renderer = Renderer::Create();
    ASSERT_TRUE(renderer.ok()) << renderer.status().ToString();
    SyntheticSessionOptions options;
    options.width = 256;
    options.height = 192;
    options.focal_px = 230.0;
    options.ring_views = 6;
    options.upper_views = 3;
    options.sparse_samples = 1000;
    options.render.msaa_samples = 1;
    auto truth = MakeSyntheticSession(*dir_, *world_, renderer->get(), options);
    ASSERT_TRUE(truth.ok()) << truth.status().ToString();
    truth_ = new SyntheticSessionTruth(*truth);
    // measure.json with the true scale, as `viewsphere measure` writes it.
    std::ofstream(*dir_ + "/measure.json") << nlohmann::json{{"scale_m_per_unit", 1.0 / truth->model_from_world.scale},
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
  const std::string exe = std::string("'") + VIEWSPHERE_EXE + "' ";
  const std::string session = "'" + *dir_ + "' ";
  const double true_mm =
      1000.0 * (CameraCenter(truth_->cam_from_world[0]) - CameraCenter(truth_->cam_from_world[3])).norm();
  std::string out;
  ASSERT_EQ(RunCommand(exe + "measure " + session + "--json --reference-mm " + std::to_string(true_mm) +
                           " --between " + truth_->image_names[0] + " " + truth_->image_names[3] + " 2>/dev/null",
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

  EXPECT_EQ(RunCommand(exe + "export " + session + "--format nerfstudio --out '" + *dir_ + "/e2e_ns' 2>/dev/null"), 0);
  EXPECT_TRUE(fs::is_regular_file(*dir_ + "/e2e_ns/transforms.json"));
  // Exit codes: no scale when required 1, missing session 3, no mesh 3, bad option 2 (CLI11: 105 -> ReportError not used).
  EXPECT_EQ(RunCommand(exe + "measure " + session + "--no-exif --require-scale 2>/dev/null >/dev/null"), 1);
  EXPECT_EQ(RunCommand(exe + "measure /nonexistent/session 2>/dev/null"), 3);
  EXPECT_EQ(RunCommand(exe + "export " + session + "--format obj 2>/dev/null"), 3);
  EXPECT_EQ(RunCommand(exe + "measure " + session + "--reference-mm 100 2>/dev/null"), 2);
  EXPECT_NE(RunCommand(exe + "export " + session + "--format fbx 2>/dev/null"), 0);
}

}  // namespace
}  // namespace viewsphere
