// `viewsphere hull` end to end on a rendered session with the renderer's
// object masks, against the synthetic world's true object box, and its bad
// inputs (clear messages, non-zero exit codes, nothing written).
#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <filesystem>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "fixtures/synthetic_session.h"
#include "recon/cloud/ply.h"
#include "recon/sfm/object_volume.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

using viewsphere_test::Describe;
using viewsphere_test::RunResult;
using viewsphere_test::WithTimeout;

class HullSessionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("vs_hull_session_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    // 18 views 320x240 on two rings, with the renderer's object masks.
    SyntheticSessionOptions options = SmallSessionOptions(320, 240, 300.0, 12, 6, 1500);
    options.write_masks = true;
    StatusOr<SyntheticSession> made = MakeDefaultSyntheticSession(*root_ + "/session", options);
    ASSERT_TRUE(made.ok()) << made.status().ToString();
    truth_ = new SyntheticSessionTruth(made->truth);
    bounds_ = new Eigen::AlignedBox3d(made->world->ObjectBounds());
    // The object's true surface in model coordinates, for a dense cloud.
    surface_ = new std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>();
    for (const SurfaceSample& sample : made->world->SampleSurface(20000, 7, /*object_only=*/true)) {
      const Eigen::Vector3d x = truth_->model_from_world.Apply(sample.position);
      surface_->emplace_back(x, (truth_->model_from_world.Apply(sample.position + sample.normal) - x).normalized());
    }
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete truth_;
    delete bounds_;
    delete surface_;
  }
  // A copy of the session to damage.
  static std::string Copy(const std::string& name) {
    const std::string dir = *root_ + "/" + name;
    fs::remove_all(dir);
    fs::copy(*root_ + "/session", dir, fs::copy_options::recursive);
    return dir;
  }
  static std::string* root_;
  static SyntheticSessionTruth* truth_;
  static Eigen::AlignedBox3d* bounds_;
  static std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>* surface_;  // model point, outward normal
};
std::string* HullSessionTest::root_ = nullptr;
SyntheticSessionTruth* HullSessionTest::truth_ = nullptr;
Eigen::AlignedBox3d* HullSessionTest::bounds_ = nullptr;
std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>* HullSessionTest::surface_ = nullptr;

TEST_F(HullSessionTest, HullOfTheRenderedObjectHoldsItsTrueBox) {
  const std::string dir = Copy("good");
  const RunResult r = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6"}, WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.err.find("hull: carving 18 views to depth 6"), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("watertight"), std::string::npos) << Describe(r);
  EXPECT_EQ(r.out.find("NOT watertight"), std::string::npos) << Describe(r);
  StatusOr<open3d::geometry::TriangleMesh> mesh = ReadMeshPly(dir + "/hull/hull.ply");
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  ASSERT_GT(mesh->triangles_.size(), 500u);
  EXPECT_TRUE(mesh->IsWatertight());
  const nlohmann::json report = nlohmann::json::parse(viewsphere_test::ReadText(dir + "/hull/hull.json"));
  EXPECT_EQ(report["views"], 18);
  EXPECT_TRUE(report["inconsistent_masks"].empty()) << "the renderer's masks agree: " << report["inconsistent_masks"].dump();
  EXPECT_EQ(report["max_depth"], 6);
  EXPECT_EQ(report["leaves_per_depth"].size(), 7u);
  EXPECT_EQ(report["mesh"]["triangles"], mesh->triangles_.size());
  // Coloured from the shots: nearly every vertex is seen by one, and the
  // colours are the object's, not the grey left where none sees it.
  ASSERT_EQ(mesh->vertex_colors_.size(), mesh->vertices_.size());
  EXPECT_GT(report["mesh"]["colored_from_images"].get<double>(), 0.9 * mesh->vertices_.size());
  int grey = 0;
  for (const Eigen::Vector3d& c : mesh->vertex_colors_) grey += (c - Eigen::Vector3d::Constant(0.5)).norm() < 1e-6;
  EXPECT_LT(grey, 0.1 * mesh->vertices_.size());

  // In the world (metres): the hull holds the object's box and is not much
  // wider; it is cut at the table (object.json knows the support), so its
  // base is the object's, not a cone under it.
  Eigen::AlignedBox3d hull_box;
  for (const Eigen::Vector3d& v : mesh->vertices_) hull_box.extend(truth_->model_from_world.ApplyInverse(v));
  const double cell_m = report["cell_size"].get<double>() / truth_->model_from_world.scale;
  const Eigen::Vector3d size = bounds_->sizes();
  std::printf("hull box (m): %.4f %.4f %.4f .. %.4f %.4f %.4f; object %.4f %.4f %.4f .. %.4f %.4f %.4f; cell %.4f m\n",
              hull_box.min().x(), hull_box.min().y(), hull_box.min().z(), hull_box.max().x(), hull_box.max().y(),
              hull_box.max().z(), bounds_->min().x(), bounds_->min().y(), bounds_->min().z(), bounds_->max().x(),
              bounds_->max().y(), bounds_->max().z(), cell_m);
  for (int axis = 0; axis < 2; ++axis) {
    EXPECT_LE(hull_box.min()[axis], bounds_->min()[axis] + cell_m) << "axis " << axis;
    EXPECT_GE(hull_box.max()[axis], bounds_->max()[axis] - cell_m) << "axis " << axis;
    EXPECT_LT(hull_box.sizes()[axis], 1.25 * size[axis]) << "axis " << axis;
  }
  EXPECT_GE(hull_box.max().z(), bounds_->max().z() - cell_m);
  EXPECT_LT(hull_box.max().z(), bounds_->max().z() + 0.1 * size.z());
  EXPECT_GE(hull_box.min().z(), -cell_m);
  EXPECT_LE(hull_box.min().z(), bounds_->min().z() + cell_m);
  EXPECT_EQ(report["cut_at_support"]["source"], "object.json") << report.dump();
  EXPECT_NE(r.out.find("cut at the support plane (from object.json)"), std::string::npos) << Describe(r);

  // Without a cleaned cloud `measure` takes the hull, says so, and its height
  // (from the table, which cuts the cone under the object) is the object's.
  const RunResult m = viewsphere_test::RunViewsphere({"measure", dir, "--json"}, WithTimeout(120));
  ASSERT_EQ(m.exit_code, 0) << Describe(m);
  const nlohmann::json measured = nlohmann::json::parse(m.out);
  EXPECT_EQ(measured["points_source"], "hull/hull.ply") << m.out;
  const double height_mm = measured["dimensions_mm"]["height"].get<double>();
  std::printf("measure on the hull: height %.1f mm (true %.1f), width %.1f, depth %.1f (true %.1f x %.1f)\n",
              height_mm, truth_->object_dimensions_mm.z(), measured["dimensions_mm"]["width"].get<double>(),
              measured["dimensions_mm"]["depth"].get<double>(), truth_->object_dimensions_mm.x(),
              truth_->object_dimensions_mm.y());
  EXPECT_NEAR(height_mm / truth_->object_dimensions_mm.z(), 1.0, 0.05);
}

// Lowest point of a session's hull.ply in the world (metres).
double HullMinWorldZ(const std::string& dir, const Sim3d& model_from_world) {
  StatusOr<open3d::geometry::TriangleMesh> mesh = ReadMeshPly(dir + "/hull/hull.ply");
  EXPECT_TRUE(mesh.ok()) << mesh.status().ToString();
  if (!mesh.ok()) return 0.0;
  double z = 1e9;
  for (const Eigen::Vector3d& v : mesh->vertices_) z = std::min(z, model_from_world.ApplyInverse(v).z());
  return z;
}

// Where object.json does not know the table, the plane `clean` found
// (dense/support_plane.json) cuts the hull, also when the object frame is
// tilted 8 degrees against the table (as a capture loop's frame can be: a
// level cut in that frame would leave the base's low side under the table);
// --no-support-cut carves under the table too, where no view from above can,
// and the hull reaches far below it.
TEST_F(HullSessionTest, TheHullIsCutAtTheTableCleanFoundAndReachesUnderItUncut) {
  const std::string dir = Copy("support");
  const std::string volume_path = dir + "/model/object.json";
  StatusOr<ObjectVolume> volume = ReadObjectVolume(volume_path);
  ASSERT_TRUE(volume.ok()) << volume.status().ToString();
  ASSERT_TRUE(std::isfinite(volume->support_z));
  volume->support_z = std::numeric_limits<double>::quiet_NaN();
  volume->model_from_object =
      Eigen::AngleAxisd(8.0 * M_PI / 180.0, volume->model_from_object.col(0)).toRotationMatrix() *
      volume->model_from_object;
  ASSERT_TRUE(WriteObjectVolume(volume_path, *volume).ok());
  // The true table, z = 0 in the world, in model coordinates.
  const Sim3d& sim = truth_->model_from_world;
  const Eigen::Vector3d normal = (sim.Apply(Eigen::Vector3d::UnitZ()) - sim.Apply(Eigen::Vector3d::Zero())).normalized();
  const Eigen::Vector4d plane(normal.x(), normal.y(), normal.z(), -normal.dot(sim.Apply(Eigen::Vector3d::Zero())));
  fs::create_directories(dir + "/dense");
  ASSERT_TRUE(WriteSupportPlane(dir + "/dense/support_plane.json", plane).ok());

  const RunResult cut = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6"}, WithTimeout(300));
  ASSERT_EQ(cut.exit_code, 0) << Describe(cut);
  const nlohmann::json report = nlohmann::json::parse(viewsphere_test::ReadText(dir + "/hull/hull.json"));
  EXPECT_EQ(report["cut_at_support"]["source"], "clean") << report.dump();
  const double cell_m = report["cell_size"].get<double>() / sim.scale;
  const double cut_z = HullMinWorldZ(dir, sim);
  EXPECT_GE(cut_z, -cell_m);
  EXPECT_LE(cut_z, bounds_->min().z() + cell_m);

  const RunResult uncut =
      viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6", "--no-support-cut"}, WithTimeout(300));
  ASSERT_EQ(uncut.exit_code, 0) << Describe(uncut);
  EXPECT_TRUE(nlohmann::json::parse(viewsphere_test::ReadText(dir + "/hull/hull.json"))["cut_at_support"].is_null());
  EXPECT_EQ(uncut.out.find("cut at the support plane"), std::string::npos) << Describe(uncut);
  const double uncut_z = HullMinWorldZ(dir, sim);
  std::printf("hull's lowest point: cut %.4f m, uncut %.4f m (table z = 0, cell %.4f m)\n", cut_z, uncut_z, cell_m);
  EXPECT_LT(uncut_z, -3.0 * cell_m) << "the cone under the base";
}

// A wrong mask (a background stroke across the object: half the object
// painted background in one shot) is named and left out, so the hull still
// holds the object; asked to keep it, the hull loses what that mask cut.
TEST_F(HullSessionTest, AMaskTheOtherViewsContradictIsNamedNotCarved) {
  const std::string dir = Copy("wrong_mask");
  std::vector<fs::path> masks;
  for (const auto& entry : fs::directory_iterator(dir + "/masks")) masks.push_back(entry.path());
  std::sort(masks.begin(), masks.end());
  ASSERT_GE(masks.size(), 18u);
  const fs::path wrong = masks[4];
  cv::Mat mask = cv::imread(wrong.string(), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(mask.empty());
  cv::Rect object = cv::boundingRect(mask);
  mask(cv::Rect(object.x, object.y, object.width / 2, object.height)).setTo(0);
  ASSERT_TRUE(cv::imwrite(wrong.string(), mask));
  const std::string shot = wrong.stem().string();  // "0005.jpg" of "0005.jpg.png"

  const RunResult r = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6"}, WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("inconsistent mask: " + shot), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("the mask of " + shot + " disagrees with the other views"), std::string::npos) << Describe(r);
  const nlohmann::json report = nlohmann::json::parse(viewsphere_test::ReadText(dir + "/hull/hull.json"));
  ASSERT_EQ(report["inconsistent_masks"].size(), 1u) << report.dump(1);
  EXPECT_EQ(report["inconsistent_masks"][0]["shot"], shot);
  EXPECT_EQ(report["inconsistent_masks"][0]["left_out"], true);
  EXPECT_EQ(report["views"], 17);
  auto hull_box_m = [&](const std::string& path) {
    StatusOr<open3d::geometry::TriangleMesh> mesh = ReadMeshPly(path);
    Eigen::AlignedBox3d box;
    if (mesh.ok())
      for (const Eigen::Vector3d& v : mesh->vertices_) box.extend(truth_->model_from_world.ApplyInverse(v));
    return box;
  };
  const double cell_m = report["cell_size"].get<double>() / truth_->model_from_world.scale;
  const Eigen::AlignedBox3d left_out = hull_box_m(dir + "/hull/hull.ply");
  ASSERT_FALSE(left_out.isEmpty());
  for (int axis = 0; axis < 2; ++axis) {
    EXPECT_LE(left_out.min()[axis], bounds_->min()[axis] + cell_m) << "axis " << axis;
    EXPECT_GE(left_out.max()[axis], bounds_->max()[axis] - cell_m) << "axis " << axis;
  }
  const RunResult kept =
      viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6", "--keep-inconsistent-masks"}, WithTimeout(300));
  ASSERT_EQ(kept.exit_code, 0) << Describe(kept);
  EXPECT_NE(kept.out.find("inconsistent mask: " + shot + " calls"), std::string::npos) << Describe(kept);
  const nlohmann::json kept_report = nlohmann::json::parse(viewsphere_test::ReadText(dir + "/hull/hull.json"));
  EXPECT_EQ(kept_report["views"], 18);
  EXPECT_LT(kept_report["volume"].get<double>(), 0.85 * report["volume"].get<double>())
      << "the wrong mask, kept, should have cut the hull";
}

TEST_F(HullSessionTest, PhotoAndFillWriteTheirFilesAndRecordThem) {
  const std::string dir = Copy("photo_fill");
  // --fill needs a dense cloud: refused up front, naming it, nothing written.
  RunResult r = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6", "--fill"}, WithTimeout(120));
  EXPECT_EQ(r.exit_code, 3) << Describe(r);
  EXPECT_NE(r.err.find(dir + "/dense/fused.ply is missing"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("run `viewsphere dense " + dir + "` first"), std::string::npos) << Describe(r);
  EXPECT_FALSE(fs::exists(dir + "/hull"));

  // A dense cloud of the true surface with a hole: no point within 20 % of
  // the object's size of its highest point.
  open3d::geometry::PointCloud fused;
  Eigen::Vector3d top = surface_->front().first;
  const Eigen::Vector3d up = truth_->model_from_world.Apply(Eigen::Vector3d::UnitZ()) -
                             truth_->model_from_world.Apply(Eigen::Vector3d::Zero());
  for (const auto& [x, n] : *surface_)
    if (x.dot(up) > top.dot(up)) top = x;
  const double size_model = bounds_->sizes().maxCoeff() * truth_->model_from_world.scale;
  const double hole_radius = 0.2 * size_model;
  for (const auto& [x, n] : *surface_) {
    if ((x - top).norm() < hole_radius) continue;
    fused.points_.push_back(x);
    fused.normals_.push_back(n);
    fused.colors_.push_back(Eigen::Vector3d::Constant(0.5));
  }
  fs::create_directories(dir + "/dense");
  ASSERT_TRUE(WriteCloudPly(dir + "/dense/fused.ply", fused).ok());

  r = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "6", "--photo", "--fill"}, WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("photo hull: "), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("fill: "), std::string::npos) << Describe(r);
  const nlohmann::json report = nlohmann::json::parse(viewsphere_test::ReadText(dir + "/hull/hull.json"));
  std::printf("photo: %s\nfill: %s\n", report["photo"].dump().c_str(), report["fill"].dump().c_str());
  ASSERT_TRUE(report["photo"].is_object());
  EXPECT_GE(report["photo"]["sweeps"].get<int>(), 1);
  EXPECT_EQ(report["photo"]["carved_per_sweep"].size(), report["photo"]["sweeps"].get<size_t>());
  EXPECT_LE(report["photo"]["volume"].get<double>(), report["photo"]["volume_visual_hull"].get<double>());
  EXPECT_DOUBLE_EQ(report["volume"].get<double>(), report["photo"]["volume"].get<double>());
  StatusOr<open3d::geometry::TriangleMesh> photo_mesh = ReadMeshPly(dir + "/hull/hull.ply");
  StatusOr<open3d::geometry::TriangleMesh> visual_mesh = ReadMeshPly(dir + "/hull/visual_hull.ply");
  ASSERT_TRUE(photo_mesh.ok() && visual_mesh.ok());
  EXPECT_GT(photo_mesh->triangles_.size(), 500u);
  EXPECT_EQ(report["visual_hull"]["triangles"], visual_mesh->triangles_.size());

  ASSERT_TRUE(report["fill"].is_object());
  EXPECT_EQ(report["fill"]["dense_cloud"], dir + "/dense/fused.ply");
  EXPECT_EQ(report["fill"]["dense_points"], fused.points_.size());
  StatusOr<open3d::geometry::PointCloud> filled = ReadCloudPly(dir + "/dense/filled.ply");
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(report["fill"]["merged_points"], filled->points_.size());
  EXPECT_TRUE(filled->HasNormals() && filled->HasColors());
  // Points were added, in the hole.
  EXPECT_GT(report["fill"]["points_added"].get<int>(), 0);
  int in_hole = 0;
  for (const Eigen::Vector3d& x : filled->points_) in_hole += (x - top).norm() < 0.8 * hole_radius;
  EXPECT_GT(in_hole, 0);
}

TEST_F(HullSessionTest, MissingOrWrongMasksAreRefusedNamingTheFile) {
  std::string dir = Copy("missing");
  const std::string mask = truth_->image_names.at(3) + ".png";
  fs::remove(dir + "/masks/" + mask);
  RunResult r = viewsphere_test::RunViewsphere({"hull", dir}, WithTimeout(120));
  EXPECT_EQ(r.exit_code, 3) << Describe(r);
  EXPECT_NE(r.err.find(dir + "/masks/" + mask + " is missing"), std::string::npos) << Describe(r);
  EXPECT_FALSE(fs::exists(dir + "/hull"));

  dir = Copy("wrong_size");
  ASSERT_TRUE(cv::imwrite(dir + "/masks/" + mask, cv::Mat(100, 100, CV_8UC1, cv::Scalar(255))));
  r = viewsphere_test::RunViewsphere({"hull", dir}, WithTimeout(120));
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_NE(r.err.find(dir + "/masks/" + mask + " is 100x100 but its shot is 320x240"), std::string::npos)
      << Describe(r);
  EXPECT_FALSE(fs::exists(dir + "/hull"));

  viewsphere_test::WriteBytes(dir + "/masks/" + mask, "not an image\n");
  r = viewsphere_test::RunViewsphere({"hull", dir}, WithTimeout(120));
  EXPECT_EQ(r.exit_code, 4) << Describe(r);
  EXPECT_NE(r.err.find(dir + "/masks/" + mask + " does not decode"), std::string::npos) << Describe(r);

  dir = Copy("no_volume");
  fs::remove(dir + "/model/object.json");
  r = viewsphere_test::RunViewsphere({"hull", dir}, WithTimeout(120));
  EXPECT_EQ(r.exit_code, 3) << Describe(r);
  EXPECT_NE(r.err.find("object.json is missing"), std::string::npos) << Describe(r);

  r = viewsphere_test::RunViewsphere({"hull", dir, "--depth", "11"}, WithTimeout(60));
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_NE(r.err.find("the hull depth must be in [1, 10]"), std::string::npos) << Describe(r);
}

}  // namespace
}  // namespace viewsphere
