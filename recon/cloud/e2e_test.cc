// End to end: `viewsphere clean SESSION` and `viewsphere mesh SESSION` on a
// synthetic session whose SESSION/dense/fused.ply this test writes from
// ground-truth surface samples (labels known), with and without the object
// masks, and the CLI's refusals of bad input that must never replace an
// existing cleaned.ply or mesh.ply.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <open3d/core/Tensor.h>
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/t/geometry/RaycastingScene.h>

#include "recon/cloud/edits.h"
#include "recon/cloud/ply.h"
#include "recon/cloud/session.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/object_volume.h"
#include "recon/cloud/test_util.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using testing_util::PointLabel;

// Runs the viewsphere executable with `args`; stdout+stderr and the exit code.
// clean and mesh on this small session take seconds; generous for slow machines.
std::string RunViewsphere(const std::vector<std::string>& args, int* exit_code) {
  const viewsphere_test::RunResult r =
      viewsphere_test::RunViewsphere(args, viewsphere_test::WithTimeout(150).MergeOutput());
  *exit_code = r.exit_code;
  return r.out;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// Labels of the points of `cloud`, each matched to its point of `input`
// (the cleanup only removes points: every point is one of the input's).
std::vector<PointLabel> LabelsOfInput(const testing_util::LabelledCloud& input,
                                      const open3d::geometry::PointCloud& cloud) {
  open3d::geometry::KDTreeFlann tree(input.cloud);
  std::vector<PointLabel> labels;
  std::vector<int> index;
  std::vector<double> squared;
  for (const Eigen::Vector3d& p : cloud.points_) {
    EXPECT_EQ(tree.SearchKNN(p, 1, index, squared), 1);
    EXPECT_LT(squared[0], 1e-10);  // float rounding only
    labels.push_back(input.labels[index[0]]);
  }
  return labels;
}

// The labelled cloud of a session's world (20 000 object and 40 000 scene
// samples), written as the session's dense/fused.ply.
testing_util::LabelledCloud WriteLabelledFusedCloud(const std::string& session_dir, const SyntheticWorld& world,
                                                    const Sim3d& model_from_world) {
  testing_util::LabelledCloudOptions cloud_options;
  cloud_options.object_samples = 20000;
  cloud_options.scene_samples = 40000;
  testing_util::LabelledCloud cloud = MakeLabelledCloud(world, model_from_world, cloud_options);
  EXPECT_TRUE(WriteCloudPly(session_dir + "/dense/fused.ply", cloud.cloud).ok());
  return cloud;
}

class CloudE2ETest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("vs_cloud_e2e_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    session_ = new std::string(*root_ + "/session");
    SyntheticSessionOptions options = SmallSessionOptions(320, 240, 300.0, 6, 3, 300);
    auto session = MakeDefaultSyntheticSession(*session_, options);
    ASSERT_TRUE(session.ok()) << session.status().ToString();
    world_ = session->world.release();
    truth_ = new SyntheticSessionTruth(session->truth);
    input_ = new testing_util::LabelledCloud(WriteLabelledFusedCloud(*session_, *world_, truth_->model_from_world));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete input_;
    delete truth_;
    delete world_;
    delete session_;
    delete root_;
  }
  // Labels of the points of `cloud` (each matched to its input point).
  static std::vector<PointLabel> LabelsOf(const open3d::geometry::PointCloud& cloud) {
    return LabelsOfInput(*input_, cloud);
  }
  static std::string* root_;
  static std::string* session_;
  static SyntheticWorld* world_;
  static SyntheticSessionTruth* truth_;
  static testing_util::LabelledCloud* input_;
};
std::string* CloudE2ETest::root_ = nullptr;
std::string* CloudE2ETest::session_ = nullptr;
SyntheticWorld* CloudE2ETest::world_ = nullptr;
SyntheticSessionTruth* CloudE2ETest::truth_ = nullptr;
testing_util::LabelledCloud* CloudE2ETest::input_ = nullptr;

TEST_F(CloudE2ETest, CleanKeepsTheObjectAndReplaysItsEditList) {
  int code = 0;
  const std::string output = RunViewsphere({"clean", *session_}, &code);
  ASSERT_EQ(code, 0) << output;
  EXPECT_NE(output.find("clean: plane: removed"), std::string::npos) << output;
  auto cleaned = ReadCloudPly(*session_ + "/dense/cleaned.ply");
  ASSERT_TRUE(cleaned.ok()) << cleaned.status().ToString();
  const std::vector<PointLabel> labels = LabelsOf(*cleaned);
  size_t object = std::count(labels.begin(), labels.end(), PointLabel::kObject);
  const size_t input_object = std::count(input_->labels.begin(), input_->labels.end(), PointLabel::kObject);
  std::fprintf(stderr, "cleaned: %zu points, %zu object of %zu\n", labels.size(), object, input_object);
  EXPECT_GE(object, 0.98 * input_object);
  EXPECT_GE(object, 0.99 * labels.size());  // what is left is the object
  EXPECT_TRUE(cleaned->HasNormals());
  EXPECT_TRUE(cleaned->HasColors());
  // The table it removed is kept for measure: the true table (world z = 0) in the model gauge.
  auto plane = ReadSupportPlane(*session_ + "/dense/support_plane.json");
  ASSERT_TRUE(plane.ok()) << plane.status().ToString();
  const Sim3d& sim = truth_->model_from_world;
  const Eigen::Vector3d up = sim.rotation * Eigen::Vector3d::UnitZ();
  EXPECT_GT(plane->head<3>().dot(up), std::cos(2.0 * M_PI / 180.0));
  EXPECT_NEAR(plane->head<3>().dot(sim.Apply(Eigen::Vector3d::Zero())) + (*plane)[3], 0.0, 0.002 * sim.scale);

  // The recorded edit list replays to the same file.
  const std::string first = ReadBytes(*session_ + "/dense/cleaned.ply");
  fs::copy_file(*session_ + "/dense/clean_edits.json", *root_ + "/edits.json", fs::copy_options::overwrite_existing);
  const std::string replay = RunViewsphere({"clean", *session_, "--edits", *root_ + "/edits.json"}, &code);
  ASSERT_EQ(code, 0) << replay;
  EXPECT_EQ(ReadBytes(*session_ + "/dense/cleaned.ply"), first);
}

TEST_F(CloudE2ETest, MeshIsCloseToTheTrueObjectAndColouredFromTheImages) {
  int code = 0;
  if (!fs::exists(*session_ + "/dense/cleaned.ply")) {
    const std::string output = RunViewsphere({"clean", *session_}, &code);
    ASSERT_EQ(code, 0) << output;
  }
  const std::string output = RunViewsphere({"mesh", *session_, "--threads", "1"}, &code);
  ASSERT_EQ(code, 0) << output;
  auto mesh = ReadMeshPly(*session_ + "/mesh/mesh.ply");
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  ASSERT_GT(mesh->triangles_.size(), 10000u);
  ASSERT_TRUE(mesh->HasVertexColors());
  // Distances to the true object surface, in the model gauge.
  const SceneMesh& scene = world_->mesh();
  std::vector<float> vertices;
  for (const Eigen::Vector3f& v : scene.vertices) {
    const Eigen::Vector3d x = truth_->model_from_world.Apply(v.cast<double>());
    vertices.insert(vertices.end(), {float(x.x()), float(x.y()), float(x.z())});
  }
  std::vector<uint32_t> triangles;
  for (size_t t = 0; t < scene.triangles.size(); ++t) {
    if (scene.triangle_labels[t] != SceneMesh::kObject) continue;
    triangles.insert(triangles.end(), {uint32_t(scene.triangles[t][0]), uint32_t(scene.triangles[t][1]),
                                       uint32_t(scene.triangles[t][2])});
  }
  namespace core = open3d::core;
  open3d::t::geometry::RaycastingScene truth(1);
  truth.AddTriangles(core::Tensor(vertices, {int64_t(vertices.size() / 3), 3}, core::Float32),
                     core::Tensor(triangles, {int64_t(triangles.size() / 3), 3}, core::UInt32));
  std::vector<float> query;
  for (const Eigen::Vector3d& v : mesh->vertices_) query.insert(query.end(), {float(v.x()), float(v.y()), float(v.z())});
  std::vector<float> distance =
      truth.ComputeDistance(core::Tensor(query, {int64_t(query.size() / 3), 3}, core::Float32), 1).ToFlatVector<float>();
  std::sort(distance.begin(), distance.end());
  const double scale = truth_->model_from_world.scale;
  const double median_mm = 1000.0 * distance[distance.size() / 2] / scale;
  const double p95_mm = 1000.0 * distance[distance.size() * 95 / 100] / scale;
  std::fprintf(stderr, "mesh: %zu vertices, distance to the true object median %.3f mm, p95 %.3f mm\n%s",
               mesh->vertices_.size(), median_mm, p95_mm, output.c_str());
  EXPECT_LT(median_mm, 0.3);  // the cloud's noise is 0.5 mm per axis
  EXPECT_LT(p95_mm, 1.0);
  // Most vertices got an image colour; the images are not the flat label colours of the cloud.
  size_t from_images = 0, total = 0;
  ASSERT_EQ(std::sscanf(output.substr(output.find("colours: ")).c_str(), "colours: %zu vertices from the images, %zu",
                        &from_images, &total),
            2)
      << output;
  EXPECT_GT(from_images, 0.9 * mesh->vertices_.size());
  size_t not_label_colour = 0;
  for (const Eigen::Vector3d& c : mesh->vertex_colors_) not_label_colour += (c - Eigen::Vector3d(0.8, 0.3, 0.2)).norm() > 0.05;
  EXPECT_GT(not_label_colour, 0.9 * mesh->vertices_.size());
}

TEST_F(CloudE2ETest, BadInputsFailClearlyAndKeepExistingOutputs) {
  const std::string dir = *root_ + "/bad";
  fs::create_directories(dir + "/dense");
  fs::create_directories(dir + "/mesh");
  int code = 0;
  std::string output = RunViewsphere({"clean", dir}, &code);
  EXPECT_EQ(code, 3) << output;
  EXPECT_NE(output.find("fused.ply does not exist"), std::string::npos) << output;
  output = RunViewsphere({"mesh", dir}, &code);
  EXPECT_EQ(code, 3) << output;
  EXPECT_NE(output.find("viewsphere dense"), std::string::npos) << output;
  output = RunViewsphere({"clean", *root_ + "/no-such-session"}, &code);
  EXPECT_NE(code, 0) << output;

  // Existing outputs that must survive every failure below.
  const std::string sentinel = "sentinel: an earlier good result\n";
  std::ofstream(dir + "/dense/cleaned.ply") << sentinel;
  std::ofstream(dir + "/mesh/mesh.ply") << sentinel;
  const auto outputs_intact = [&] {
    EXPECT_EQ(ReadBytes(dir + "/dense/cleaned.ply"), sentinel);
    EXPECT_EQ(ReadBytes(dir + "/mesh/mesh.ply"), sentinel);
  };

  ASSERT_TRUE(WriteCloudPly(dir + "/dense/fused.ply", open3d::geometry::PointCloud()).ok());
  output = RunViewsphere({"clean", dir}, &code);
  EXPECT_EQ(code, 1) << output;
  EXPECT_NE(output.find("holds no points"), std::string::npos) << output;
  outputs_intact();

  open3d::geometry::PointCloud tiny;
  for (int i = 0; i < 20; ++i) tiny.points_.emplace_back(0.01 * i, 0.0, 0.0);
  ASSERT_TRUE(WriteCloudPly(dir + "/dense/fused.ply", tiny).ok());
  output = RunViewsphere({"clean", dir}, &code);
  EXPECT_EQ(code, 1) << output;
  EXPECT_NE(output.find("20 points"), std::string::npos) << output;
  outputs_intact();

  // mesh reads cleaned.ply first: a damaged one is reported, not meshed.
  output = RunViewsphere({"mesh", dir}, &code);
  EXPECT_EQ(code, 4) << output;
  EXPECT_NE(output.find("cleaned.ply"), std::string::npos) << output;
  outputs_intact();
  fs::rename(dir + "/dense/cleaned.ply", dir + "/dense/cleaned.keep");
  output = RunViewsphere({"mesh", dir}, &code);  // the tiny fused.ply
  EXPECT_EQ(code, 1) << output;
  EXPECT_NE(output.find("20 points"), std::string::npos) << output;
  fs::rename(dir + "/dense/cleaned.keep", dir + "/dense/cleaned.ply");
  outputs_intact();

  std::ofstream(dir + "/edits.json") << "{\"version\": 1, \"edits\": [\n  {\"op\": \"delete_box\", \"center\": [0, 0, 0], "
                                        "\"half_size\": [1, -1, 1]}\n]}\n";
  output = RunViewsphere({"clean", dir, "--edits", dir + "/edits.json"}, &code);
  EXPECT_EQ(code, 4) << output;
  EXPECT_NE(output.find("edits[0]"), std::string::npos) << output;
  EXPECT_NE(output.find("half_size"), std::string::npos) << output;
  std::ofstream(dir + "/edits.json") << "{\"version\": 1,\n \"edits\": [\n  {\"op\": \"delete_box\",,}\n]}\n";
  output = RunViewsphere({"clean", dir, "--edits", dir + "/edits.json"}, &code);
  EXPECT_EQ(code, 4) << output;
  EXPECT_NE(output.find("edits.json:3:"), std::string::npos) << output;
  outputs_intact();

  std::ofstream(dir + "/dense/fused.ply") << "ply\nformat binary_little_endian 1.0\nelement vertex 100\n";
  output = RunViewsphere({"clean", dir}, &code);
  EXPECT_EQ(code, 4) << output;
  outputs_intact();
}

// The same kind of session with the object masks `viewsphere segment` would
// write (the renderer's exact ones): clean removes their background first.
class CloudMasksE2ETest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(
        (fs::temp_directory_path() / ("vs_cloud_masks_e2e_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    session_ = new std::string(*root_ + "/session");
    SyntheticSessionOptions options = SmallSessionOptions(320, 240, 300.0, 6, 3, 300);
    options.write_masks = true;
    auto session = MakeDefaultSyntheticSession(*session_, options);
    ASSERT_TRUE(session.ok()) << session.status().ToString();
    input_ = new testing_util::LabelledCloud(
        WriteLabelledFusedCloud(*session_, *session->world, session->truth.model_from_world));
    model_from_world_ = new Sim3d(session->truth.model_from_world);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete model_from_world_;
    delete input_;
    delete session_;
    delete root_;
  }
  // Labels of the points of `cloud` (each matched to its input point).
  static std::vector<PointLabel> LabelsOf(const open3d::geometry::PointCloud& cloud) {
    return LabelsOfInput(*input_, cloud);
  }
  static size_t Count(const std::vector<PointLabel>& labels, PointLabel label) {
    return std::count(labels.begin(), labels.end(), label);
  }
  static std::string* root_;
  static std::string* session_;
  static testing_util::LabelledCloud* input_;
  static Sim3d* model_from_world_;
};
Sim3d* CloudMasksE2ETest::model_from_world_ = nullptr;
std::string* CloudMasksE2ETest::root_ = nullptr;
std::string* CloudMasksE2ETest::session_ = nullptr;
testing_util::LabelledCloud* CloudMasksE2ETest::input_ = nullptr;

TEST_F(CloudMasksE2ETest, TheMasksRemoveTheBackgroundFirstAndTheListReplays) {
  // keep_masks alone: what the masks call background.
  auto model = ReadSparseModel(*session_ + "/model");
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  auto masks = ReadSessionMasks(*session_, *model);
  ASSERT_TRUE(masks.ok()) << masks.status().ToString();
  ASSERT_EQ(masks->size(), model->images.size());
  EditContext context;
  context.model = &*model;
  context.masks = &*masks;
  CloudEditor masked(std::make_shared<open3d::geometry::PointCloud>(input_->cloud));
  ASSERT_TRUE(masked.Apply(MaskEdit(), context).ok());
  // The labelled cloud samples the whole scene, much of which no shot sees;
  // a dense cloud holds what two shots or more see: the test's measure.
  std::vector<size_t> seen_twice;
  for (size_t i = 0; i < input_->cloud.points_.size(); ++i) {
    int views = 0;
    for (const auto& [id, image] : model->images) {
      const CameraIntrinsics& camera = model->cameras.at(image.camera_id).intrinsics;
      ASSERT_EQ(camera.model, "PINHOLE");
      const Eigen::Vector3d x = image.cam_from_world * input_->cloud.points_[i];
      if (x.z() <= 0.0) continue;
      const double u = camera.params[0] * x.x() / x.z() + camera.params[2];
      const double v = camera.params[1] * x.y() / x.z() + camera.params[3];
      views += u >= 0.0 && u < camera.width && v >= 0.0 && v < camera.height;
    }
    if (views >= 2) seen_twice.push_back(i);
  }
  const std::vector<size_t> kept = masked.KeptIndices();
  std::vector<PointLabel> seen_labels;
  std::vector<size_t> seen_kept;
  for (size_t i : seen_twice) {
    if (std::binary_search(kept.begin(), kept.end(), i)) seen_kept.push_back(seen_labels.size());
    seen_labels.push_back(input_->labels[i]);
  }
  const std::vector<double> all = testing_util::KeptShareByLabel(input_->labels, kept);
  const std::vector<double> seen = testing_util::KeptShareByLabel(seen_labels, seen_kept);
  std::fprintf(stderr,
               "keep_masks alone keeps: object %.4f, table %.4f, background %.4f, outliers %.4f of all points; "
               "of the %zu points two shots see: object %.4f, table %.4f (%zu), background %.4f (%zu), outliers "
               "%.4f (%zu)\n",
               all[0], all[1], all[2], all[3], seen_twice.size(), seen[0], seen[1],
               Count(seen_labels, PointLabel::kTable), seen[2], Count(seen_labels, PointLabel::kBackground), seen[3],
               Count(seen_labels, PointLabel::kOutlier));
  // Silhouettes testify only where a shot sees a point: background that the
  // few shots seeing it all see behind the object stays (0.25 measured with
  // these 9 shots); the automatic cleanup takes it after.
  EXPECT_GE(all[static_cast<int>(PointLabel::kObject)], 0.99);
  EXPECT_LE(seen[static_cast<int>(PointLabel::kBackground)], 0.35);
  EXPECT_LE(seen[static_cast<int>(PointLabel::kTable)], 0.2);
  EXPECT_LE(seen[static_cast<int>(PointLabel::kOutlier)], 0.2);

  // `viewsphere clean`: keep_masks, then the automatic cleanup.
  int code = 0;
  const std::string output = RunViewsphere({"clean", *session_}, &code);
  ASSERT_EQ(code, 0) << output;
  EXPECT_NE(output.find("using " + std::to_string(model->images.size()) + " object masks"), std::string::npos)
      << output;
  EXPECT_NE(output.find("removed keep_masks"), std::string::npos) << output;
  auto edits = ReadEditList(*session_ + "/dense/clean_edits.json");
  ASSERT_TRUE(edits.ok()) << edits.status().ToString();
  ASSERT_EQ(edits->size(), 2u);
  EXPECT_EQ(EditName((*edits)[0]), "keep_masks");
  EXPECT_EQ(EditName((*edits)[1]), "automatic");
  auto cleaned = ReadCloudPly(*session_ + "/dense/cleaned.ply");
  ASSERT_TRUE(cleaned.ok()) << cleaned.status().ToString();
  const std::vector<PointLabel> labels = LabelsOf(*cleaned);
  const size_t input_object = Count(input_->labels, PointLabel::kObject);
  std::fprintf(stderr, "clean with masks: %zu points, object %zu of %zu, table %zu, background %zu, outliers %zu; "
               "support plane %s\n", labels.size(), Count(labels, PointLabel::kObject), input_object,
               Count(labels, PointLabel::kTable), Count(labels, PointLabel::kBackground),
               Count(labels, PointLabel::kOutlier),
               fs::exists(*session_ + "/dense/support_plane.json") ? "written" : "not written");
  EXPECT_GE(Count(labels, PointLabel::kObject), 0.98 * input_object);
  EXPECT_EQ(Count(labels, PointLabel::kBackground), 0u);
  EXPECT_GE(Count(labels, PointLabel::kObject), 0.99 * labels.size());
  // What the masks leave of the table (around the object's base) still gives
  // measure its plane: the true table (world z = 0) in the model gauge.
  auto plane = ReadSupportPlane(*session_ + "/dense/support_plane.json");
  ASSERT_TRUE(plane.ok()) << plane.status().ToString();
  const Sim3d& sim = *model_from_world_;
  const Eigen::Vector3d up = sim.rotation * Eigen::Vector3d::UnitZ();
  const double angle_deg = std::acos(std::min(1.0, plane->head<3>().dot(up))) * 180.0 / M_PI;
  const double offset_mm =
      1000.0 * (plane->head<3>().dot(sim.Apply(Eigen::Vector3d::Zero())) + (*plane)[3]) / sim.scale;
  std::fprintf(stderr, "support plane after the masks: %.3f deg from the true up, %.3f mm from the true table\n",
               angle_deg, offset_mm);
  EXPECT_LT(angle_deg, 2.0);
  EXPECT_LT(std::abs(offset_mm), 2.0);

  // The recorded list replays to the same cloud.
  const std::string first = ReadBytes(*session_ + "/dense/cleaned.ply");
  fs::copy_file(*session_ + "/dense/clean_edits.json", *root_ + "/edits.json", fs::copy_options::overwrite_existing);
  const std::string replay = RunViewsphere({"clean", *session_, "--edits", *root_ + "/edits.json"}, &code);
  ASSERT_EQ(code, 0) << replay;
  auto replayed = ReadCloudPly(*session_ + "/dense/cleaned.ply");
  ASSERT_TRUE(replayed.ok()) << replayed.status().ToString();
  EXPECT_EQ(replayed->points_.size(), cleaned->points_.size());
  EXPECT_EQ(ReadBytes(*session_ + "/dense/cleaned.ply"), first);

  // --no-masks: the automatic cleanup alone.
  const std::string unmasked = RunViewsphere({"clean", *session_, "--no-masks"}, &code);
  ASSERT_EQ(code, 0) << unmasked;
  auto unmasked_cloud = ReadCloudPly(*session_ + "/dense/cleaned.ply");
  ASSERT_TRUE(unmasked_cloud.ok()) << unmasked_cloud.status().ToString();
  const std::vector<PointLabel> unmasked_labels = LabelsOf(*unmasked_cloud);
  std::fprintf(stderr, "clean --no-masks: %zu points, object %zu, table %zu, background %zu, outliers %zu\n",
               unmasked_labels.size(), Count(unmasked_labels, PointLabel::kObject),
               Count(unmasked_labels, PointLabel::kTable), Count(unmasked_labels, PointLabel::kBackground),
               Count(unmasked_labels, PointLabel::kOutlier));
  EXPECT_EQ(unmasked.find("keep_masks"), std::string::npos) << unmasked;
  auto automatic_only = ReadEditList(*session_ + "/dense/clean_edits.json");
  ASSERT_TRUE(automatic_only.ok()) << automatic_only.status().ToString();
  ASSERT_EQ(automatic_only->size(), 1u);
  EXPECT_EQ(EditName(automatic_only->front()), "automatic");
  CleanSessionOptions no_masks;
  no_masks.use_masks = false;
  auto report = CleanSession(*session_, no_masks);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  for (const auto& [name, count] : report->removed) EXPECT_NE(name, "keep_masks");
}

TEST_F(CloudMasksE2ETest, ABrokenMaskIsNamedAndNothingIsReplaced) {
  const std::string dir = *root_ + "/broken";
  fs::copy(*session_, dir, fs::copy_options::recursive);
  const std::string sentinel = "sentinel: an earlier good result\n";
  std::ofstream(dir + "/dense/cleaned.ply") << sentinel;
  const std::string mask = dir + "/masks/" + fs::directory_iterator(dir + "/masks")->path().filename().string();
  std::ofstream(mask) << "not a png";
  int code = 0;
  std::string output = RunViewsphere({"clean", dir}, &code);
  EXPECT_EQ(code, 4) << output;
  EXPECT_NE(output.find(mask), std::string::npos) << output;
  EXPECT_NE(output.find("--no-masks"), std::string::npos) << output;
  EXPECT_EQ(ReadBytes(dir + "/dense/cleaned.ply"), sentinel);
  output = RunViewsphere({"clean", dir, "--no-masks"}, &code);
  EXPECT_EQ(code, 0) << output;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewsphere
