// `viewsphere hull` end to end on a rendered session with the renderer's
// object masks, against the synthetic world's true object box, and its bad
// inputs (clear messages, non-zero exit codes, nothing written).
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>

#include "fixtures/synthetic_session.h"
#include "recon/cloud/ply.h"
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
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete truth_;
    delete bounds_;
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
};
std::string* HullSessionTest::root_ = nullptr;
SyntheticSessionTruth* HullSessionTest::truth_ = nullptr;
Eigen::AlignedBox3d* HullSessionTest::bounds_ = nullptr;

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
  // wider. Below the object the views from above cannot carve (the hull's
  // cone under it reaches the carved region's floor), so z min is not checked.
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
