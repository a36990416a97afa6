// End to end: `viewsphere replay FOLDER --session DIR --poses MODEL
// [--poses-unit m|mm]` of the built executable. A rendered walk of the
// synthetic world with its true cameras as a COLMAP model: every shot at
// exactly its given pose, the points on the true surface, `measure` taking its
// scale from the poses, `resume` from the session's own copy of them; every
// bad input refused naming the file before anything is written; the Middlebury
// dinoSparseRing (weakly textured) with its ground-truth cameras written by
// `bench poses-from-middlebury`.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <set>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/session_store.h"
#include "capture/stats.h"
#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/known_poses.h"
#include "recon/sfm/object_volume.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {

using viewsphere_test::Describe;
using viewsphere_test::FilesBelow;
using viewsphere_test::ReadText;
using viewsphere_test::RunResult;
using viewsphere_test::RunViewsphere;
using viewsphere_test::TempDir;
using viewsphere_test::WithTimeout;
namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;
const std::string kDinoDir = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets/middlebury_dinoSparseRing";

const SyntheticWorld& World() {
  static const SyntheticWorld* world = new SyntheticWorld(SyntheticSceneOptions());
  return *world;
}

CameraIntrinsics WalkIntrinsics() {
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = 640;
  intrinsics.height = 480;
  intrinsics.params = {560, 560, 320, 240};
  return intrinsics;
}

// Renders a ring of 12 views (30° steps, 20° elevation) and 4 from above
// (50°) into `dir` as view_NN.png; their true cam_from_world by file name.
std::map<std::string, Rigid3d> RenderWalk(const std::string& dir) {
  static Renderer* renderer = [] {
    auto created = Renderer::Create();
    VS_CHECK(created.ok());
    return created->release();
  }();
  fs::create_directories(dir);
  const Eigen::AlignedBox3d bounds = World().ObjectBounds();
  const double radius = 0.5 * bounds.diagonal().norm();
  std::vector<std::pair<double, double>> views;
  for (int i = 0; i < 12; ++i) views.push_back({30.0 * i, 20.0});
  for (double az : {15.0, 105.0, 195.0, 285.0}) views.push_back({az, 50.0});
  RenderOptions render;
  render.msaa_samples = 1;
  std::map<std::string, Rigid3d> poses;
  for (size_t i = 0; i < views.size(); ++i) {
    const double az = views[i].first * kPi / 180, el = views[i].second * kPi / 180;
    const Eigen::Vector3d eye =
        bounds.center() + 2.6 * radius * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const Rigid3d pose = LookAt(eye, bounds.center(), Eigen::Vector3d::UnitZ());
    auto result = renderer->Render(World(), WalkIntrinsics(), pose, render);
    EXPECT_TRUE(result.ok()) << result.status().ToString();
    if (!result.ok()) continue;
    char name[32];
    std::snprintf(name, sizeof(name), "view_%02zu.png", i);
    EXPECT_TRUE(cv::imwrite(dir + "/" + name, result->image));
    poses[name] = pose;
  }
  return poses;
}

// The poses as a COLMAP text model (one camera), plus an image not in the folder.
void WritePosesModel(const std::map<std::string, Rigid3d>& poses, const CameraIntrinsics& camera,
                     const std::string& dir) {
  KnownPoses known;
  for (const auto& [name, pose] : poses) known.by_name[name] = KnownPose{pose, camera};
  known.by_name["not_in_the_folder.png"] =
      KnownPose{LookAt(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY()), camera};
  const SparseModel model = KnownPosesModel(known);
  ASSERT_TRUE(WriteSparseModel(model, dir, ModelFormat::kText).ok());
}

struct ReplayOutput {
  std::vector<nlohmann::json> shots;
  nlohmann::json summary;
};

ReplayOutput ParseJsonLines(const RunResult& r) {
  ReplayOutput out;
  std::istringstream lines(r.out);
  std::string line;
  while (std::getline(lines, line)) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) continue;
    if (j.contains("summary"))
      out.summary = j["summary"];
    else if (j.contains("shot"))
      out.shots.push_back(j);
  }
  return out;
}

// Largest coordinate difference of the model's poses from `given`, over the images of both.
double MaxPoseDifference(const SparseModel& model, const std::map<std::string, Rigid3d>& given, int* compared,
                         int* bit_identical) {
  double worst = 0.0;
  *compared = *bit_identical = 0;
  for (const auto& [id, image] : model.images) {
    auto it = given.find(image.name);
    if (it == given.end()) continue;
    ++*compared;
    const double q = (image.cam_from_world.rotation.coeffs() - it->second.rotation.coeffs()).cwiseAbs().maxCoeff();
    const double t = (image.cam_from_world.translation - it->second.translation).cwiseAbs().maxCoeff();
    worst = std::max({worst, q, t});
    *bit_identical += q == 0.0 && t == 0.0 ? 1 : 0;
  }
  return worst;
}

// Quantiles (mm) of each model point's distance from the surface, along the
// observing ray that comes nearest: the 50th, 80th and 95th percentile.
std::vector<double> SurfaceErrorMm(const SparseModel& model) {
  std::vector<double> errors;
  for (const auto& [id, point] : model.points3D) {
    double best = 1e9;
    for (const TrackElement& element : point.track) {
      const Eigen::Vector3d center = CameraCenter(model.images.at(element.image_id).cam_from_world);
      const Eigen::Vector3d ray = point.xyz - center;
      if (const std::optional<RayHit> hit = World().Raycast(center, ray.normalized()))
        best = std::min(best, 1000.0 * std::abs(ray.norm() - hit->distance));
    }
    if (best < 1e9) errors.push_back(best);
  }
  if (errors.empty()) return {1e9, 1e9, 1e9};
  std::sort(errors.begin(), errors.end());
  std::vector<double> quantiles;
  for (double q : {0.5, 0.8, 0.95}) quantiles.push_back(errors[static_cast<size_t>(q * (errors.size() - 1))]);
  return quantiles;
}

TEST(ReplayPosesE2eTest, EveryShotKeepsItsGivenPoseMeasureSaysPosesAndResumeUsesTheSessionsCopy) {
  TempDir tmp;
  const std::map<std::string, Rigid3d> poses = RenderWalk(tmp.Sub("walk"));
  ASSERT_EQ(poses.size(), 16u);
  WritePosesModel(poses, WalkIntrinsics(), tmp.Sub("poses"));
  const std::string session = tmp.Sub("s");
  const RunResult r = RunViewsphere(
      {"replay", tmp.Sub("walk"), "--session", session, "--poses", tmp.Sub("poses"), "--poses-unit", "m", "--json"},
      WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.err.find("16 files matched by name"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("1 of its images are not in the folder (ignored)"), std::string::npos) << r.err;
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_EQ(out.shots.size(), 16u) << Describe(r);
  int registered = 0;
  for (const nlohmann::json& shot : out.shots) registered += shot.value("status", "") == "registered" ? 1 : 0;
  EXPECT_EQ(registered, 16) << Describe(r);
  EXPECT_EQ(out.summary.value("registered", 0), 16) << out.summary.dump();
  EXPECT_EQ(out.summary["intrinsics"].value("fixed", false), true) << out.summary.dump();

  StatusOr<SparseModel> model = ReadSparseModel(session + "/model");
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  int compared = 0, identical = 0;
  const double difference = MaxPoseDifference(*model, poses, &compared, &identical);
  EXPECT_EQ(compared, 16);
  EXPECT_LE(difference, 1e-9);
  const std::vector<double> surface_mm = SurfaceErrorMm(*model);
  // Bit-identical in the engine; reading the model file back normalizes each quaternion once more.
  std::printf("replay --poses: %d/16 registered, %d of them bit-identical to the given poses as read back (largest "
              "difference %.3g), %zu points, distance from the surface median %.3f mm, 80th percentile %.3f mm, "
              "95th %.3f mm\n",
              registered, identical, difference, model->points3D.size(), surface_mm[0], surface_mm[1], surface_mm[2]);
  EXPECT_GT(model->points3D.size(), 1000u);
  EXPECT_LT(surface_mm[0], 0.5);
  EXPECT_LT(surface_mm[1], 2.5);
  EXPECT_LT(surface_mm[2], 10.0);
  EXPECT_TRUE(fs::is_regular_file(session + "/model/object.json"));
  const nlohmann::json info = nlohmann::json::parse(ReadText(session + "/poses/poses.json"));
  EXPECT_EQ(info.value("unit", ""), "m");
  EXPECT_EQ(info.value("images", 0), 17);

  // measure: the scale is the poses' (1 unit = 1 m), no EXIF or markers needed.
  const RunResult m = RunViewsphere({"measure", session, "--json"}, WithTimeout(120));
  ASSERT_EQ(m.exit_code, 0) << Describe(m);
  const nlohmann::json measured = nlohmann::json::parse(m.out, nullptr, false);
  ASSERT_FALSE(measured.is_discarded()) << m.out;
  EXPECT_EQ(measured.value("scale_source", ""), "poses") << m.out;
  EXPECT_DOUBLE_EQ(measured.value("scale_m_per_unit", 0.0), 1.0) << m.out;

  // resume: the session's copy of the poses, even with the original model gone.
  fs::remove_all(tmp.Sub("poses"));
  const RunResult resumed = RunViewsphere({"resume", session, "--json"}, WithTimeout(300));
  ASSERT_EQ(resumed.exit_code, 0) << Describe(resumed);
  EXPECT_EQ(ParseJsonLines(resumed).summary.value("registered", 0), 16) << Describe(resumed);
  StatusOr<SparseModel> again = ReadSparseModel(session + "/model");
  ASSERT_TRUE(again.ok());
  EXPECT_LE(MaxPoseDifference(*again, poses, &compared, &identical), 1e-9);
  EXPECT_EQ(compared, 16);

  // A damaged copy: resume refuses naming it, and no saved shot is lost.
  const std::set<std::string> files = FilesBelow(session + "/shots");
  const std::string shot1 = ReadText(session + "/shots/0001.jpg");
  std::string images = ReadText(session + "/poses/images.txt");
  const size_t line = images.find("\n1 ");
  ASSERT_NE(line, std::string::npos);
  images.replace(line + 3, images.find(' ', line + 3) - (line + 3), "7");
  std::ofstream(session + "/poses/images.txt") << images;
  const RunResult damaged = RunViewsphere({"resume", session}, WithTimeout(120));
  EXPECT_NE(damaged.exit_code, 0) << Describe(damaged);
  EXPECT_NE(damaged.err.find(session + "/poses/images.txt"), std::string::npos) << Describe(damaged);
  EXPECT_EQ(FilesBelow(session + "/shots"), files);
  EXPECT_EQ(ReadText(session + "/shots/0001.jpg"), shot1);
}

// Each bad input of the poses: a non-zero exit before anything is written,
// the message naming the file.
TEST(ReplayPosesE2eTest, BadPosesAreRefusedNamingTheFileAndNoSessionIsWritten) {
  TempDir tmp;
  const std::string folder = tmp.Sub("walk");
  fs::create_directories(folder);
  std::map<std::string, Rigid3d> poses;
  const cv::Mat image(480, 640, CV_8UC3, cv::Scalar(30, 60, 90));
  for (int i = 0; i < 3; ++i) {
    const std::string name = "view_0" + std::to_string(i) + ".png";
    ASSERT_TRUE(cv::imwrite(folder + "/" + name, image));
    poses[name] = LookAt(Eigen::Vector3d(std::cos(i), std::sin(i), 0.3), Eigen::Vector3d::Zero(),
                         Eigen::Vector3d::UnitZ());
  }
  struct Case {
    std::string what;
    std::function<void(const std::string& dir)> make;  // writes the poses model into dir
    std::vector<std::string> extra_args;
    std::string named;  // the message names this (relative to the model folder when it starts with '/')
    std::string says;
  };
  auto good = [&](const std::string& dir) { WritePosesModel(poses, WalkIntrinsics(), dir); };
  const std::vector<Case> cases = {
      {"missing folder", [](const std::string&) {}, {}, "", "is not a folder"},
      {"missing images.txt", [&](const std::string& dir) { good(dir); fs::remove(dir + "/images.txt"); }, {},
       "/images.txt", "no "},
      {"a file without a pose",
       [&](const std::string& dir) {
         std::map<std::string, Rigid3d> fewer = poses;
         fewer.erase("view_01.png");
         WritePosesModel(fewer, WalkIntrinsics(), dir);
       },
       {}, "view_01.png", "has no pose"},
      {"another size",
       [&](const std::string& dir) {
         CameraIntrinsics half = WalkIntrinsics();
         half.width = 320;
         half.height = 240;
         half.params = {280, 280, 160, 120};
         WritePosesModel(poses, half, dir);
       },
       {}, "view_00.png", "320x240"},
      {"a quaternion that is no rotation",
       [&](const std::string& dir) {
         good(dir);
         std::string text = ReadText(dir + "/images.txt");
         const size_t first = text.find("\n1 ");
         text.replace(first + 3, text.find(' ', first + 3) - (first + 3), "3");
         std::ofstream(dir + "/images.txt") << text;
       },
       {}, "/images.txt", "not a rotation"},
      {"an unsupported camera model",
       [&](const std::string& dir) {
         good(dir);
         std::ofstream(dir + "/cameras.txt") << "1 FOV 640 480 560 560 320 240 0.1\n";
       },
       {}, "/cameras.txt", "FOV"},
      {"an unknown unit", good, {"--poses-unit", "cm"}, "--poses-unit", "cm"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const std::string model = tmp.Sub("poses_" + std::to_string(i));
    c.make(model);
    const std::string session = tmp.Sub("s_" + std::to_string(i));
    std::vector<std::string> args = {"replay", folder, "--session", session, "--poses", model};
    args.insert(args.end(), c.extra_args.begin(), c.extra_args.end());
    const RunResult r = RunViewsphere(args, WithTimeout(60));
    EXPECT_NE(r.exit_code, 0) << c.what << "\n" << Describe(r);
    const std::string named = c.named.empty() ? model : (c.named[0] == '/' ? model + c.named : c.named);
    EXPECT_NE(r.err.find(named), std::string::npos) << c.what << ": should name " << named << "\n" << Describe(r);
    EXPECT_NE(r.err.find(c.says), std::string::npos) << c.what << ": should say " << c.says << "\n" << Describe(r);
    EXPECT_FALSE(fs::exists(session)) << c.what << ": nothing may be written";
  }
}

// The real weakly textured dino with its ground-truth cameras.
TEST(ReplayPosesE2eTest, TheDinoRingWithItsTrueCamerasRegistersEveryViewAndItsFrameStandsOnTheRing) {
  TempDir tmp;
  const RunResult converted =
      RunViewsphere({"bench", "poses-from-middlebury", kDinoDir + "/dinoSR_par.txt", tmp.Sub("poses")}, WithTimeout(60));
  ASSERT_EQ(converted.exit_code, 0) << Describe(converted);
  ASSERT_TRUE(fs::is_regular_file(tmp.Sub("poses") + "/cameras.txt"));
  const std::string session = tmp.Sub("s");
  const RunResult r = RunViewsphere(
      {"replay", kDinoDir, "--session", session, "--poses", tmp.Sub("poses"), "--poses-unit", "m", "--json"},
      WithTimeout(300));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  EXPECT_EQ(out.summary.value("registered", 0), 16) << Describe(r);
  StatusOr<SparseModel> model = ReadSparseModel(session + "/model");
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(model->images.size(), 16u);
  EXPECT_GT(model->points3D.size(), 200u);

  // The ring's axis: the normal of the plane through the camera centres.
  std::vector<Eigen::Vector3d> centers;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : model->images) {
    centers.push_back(CameraCenter(image.cam_from_world));
    mean += centers.back();
  }
  mean /= static_cast<double>(centers.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& c : centers) scatter += (c - mean) * (c - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  const Eigen::Vector3d ring_axis = solver.eigenvectors().col(0);
  StatusOr<ObjectVolume> volume = ReadObjectVolume(session + "/model/object.json");
  ASSERT_TRUE(volume.ok()) << volume.status().ToString();
  const Eigen::Vector3d z = volume->model_from_object.col(2);
  const double angle_deg = std::acos(std::min(1.0, std::abs(z.dot(ring_axis)))) * 180.0 / kPi;

  const RunResult m = RunViewsphere({"measure", session, "--json"}, WithTimeout(120));
  ASSERT_EQ(m.exit_code, 0) << Describe(m);
  const nlohmann::json measured = nlohmann::json::parse(m.out, nullptr, false);
  ASSERT_FALSE(measured.is_discarded()) << m.out;
  std::printf("dino replay --poses: %d/16 registered, %zu points, object z %.2f deg from the ring's axis, measure: "
              "scale source %s, %s\n",
              out.summary.value("registered", 0), model->points3D.size(), angle_deg,
              measured.value("scale_source", "").c_str(), measured["dimensions_mm"].dump().c_str());
  EXPECT_LT(angle_deg, 5.0);
  EXPECT_EQ(measured.value("scale_source", ""), "poses") << m.out;
}

}  // namespace
}  // namespace viewsphere
