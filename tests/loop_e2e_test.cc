// End to end: the guided loop commands (`replay`, `capture`, `resume`,
// `demo`) of the built executable on rendered folders of the synthetic world
// and on templeSparseRing: registrations, hints, triage, colmap failures and
// a SIGKILL in the middle of an SfM update.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/session_store.h"
#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/object_volume.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {

using viewsphere_test::Describe;
using viewsphere_test::RunResult;
using viewsphere_test::RunViewsphere;
using viewsphere_test::TempDir;
using viewsphere_test::WithTimeout;
namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;
const std::string kCameraParams = "PINHOLE 560,560,320,240";

struct View {
  double azimuth_deg, elevation_deg, distance_radii;
};

// Renders the textured synthetic object at `views` into `dir` as view_NN.png
// (640x480, f = 560 px, as kCameraParams says).
void RenderFolder(const std::string& dir, const std::vector<View>& views) {
  static const SyntheticWorld* world = new SyntheticWorld(SyntheticSceneOptions());
  static Renderer* renderer = [] {
    auto created = Renderer::Create();
    VS_CHECK(created.ok());
    return created->release();
  }();
  fs::create_directories(dir);
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = 640;
  intrinsics.height = 480;
  intrinsics.params = {560, 560, 320, 240};
  const Eigen::AlignedBox3d bounds = world->ObjectBounds();
  const double radius = 0.5 * bounds.diagonal().norm();
  RenderOptions render;
  render.msaa_samples = 1;
  for (size_t i = 0; i < views.size(); ++i) {
    const double az = views[i].azimuth_deg * kPi / 180, el = views[i].elevation_deg * kPi / 180;
    const Eigen::Vector3d eye = bounds.center() + views[i].distance_radii * radius *
                                                      Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    auto result = renderer->Render(*world, intrinsics, LookAt(eye, bounds.center(), Eigen::Vector3d::UnitZ()), render);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    char name[32];
    std::snprintf(name, sizeof(name), "view_%02zu.png", i);
    ASSERT_TRUE(cv::imwrite(dir + "/" + name, result->image));
  }
}

std::vector<View> Ring(int n, double step_deg, double elevation = 20.0, double distance = 2.6) {
  std::vector<View> views;
  for (int i = 0; i < n; ++i) views.push_back({i * step_deg, elevation, distance});
  return views;
}

struct ReplayOutput {
  std::vector<nlohmann::json> shots;    // one per shot, in order
  std::vector<nlohmann::json> retries;  // shots registered by the final retry
  nlohmann::json summary;
};

ReplayOutput ParseJsonLines(const RunResult& r) {
  ReplayOutput out;
  std::istringstream lines(r.out);
  std::string line;
  while (std::getline(lines, line)) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << "not JSON: " << line << "\n" << Describe(r);
    if (j.is_discarded()) continue;
    if (j.contains("summary"))
      out.summary = j["summary"];
    else if (j.value("retry", false))
      out.retries.push_back(j);
    else
      out.shots.push_back(j);
  }
  return out;
}

int CountStatus(const ReplayOutput& out, const std::string& status) {
  int n = 0;
  for (const auto& shot : out.shots) n += shot.value("status", "") == status ? 1 : 0;
  return n;
}

TEST(LoopE2eTest, ReplayOfASyntheticWalkRegistersHintsAndWritesTheModel) {
  TempDir tmp;
  std::vector<View> views = Ring(12, 30.0);
  for (double az : {15.0, 105.0, 195.0, 285.0}) views.push_back({az, 50.0, 2.6});
  RenderFolder(tmp.Sub("walk"), views);
  const RunResult r = RunViewsphere(
      {"replay", tmp.Sub("walk"), "--session", tmp.Sub("s"), "--json", "--camera-params", kCameraParams},
      WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_EQ(out.shots.size(), views.size()) << Describe(r);
  EXPECT_EQ(out.shots[0]["status"], "waiting");
  EXPECT_EQ(out.shots[0]["file"], "view_00.png");
  EXPECT_EQ(out.shots[1]["status"], "registered") << out.shots[1].dump();
  EXPECT_EQ(out.shots[1]["also_registered"][0], "view_00.png");
  EXPECT_EQ(CountStatus(out, "rejected"), 0) << "a replay rejects off-hint shots only with --strict";
  EXPECT_GE(out.summary["registered"].get<int>(), 15) << Describe(r);
  EXPECT_EQ(out.summary["shots"], views.size());
  // Hints: horizontal while the ring is open, then replenish (or complete).
  std::set<std::string> kinds;
  for (const auto& shot : out.shots) {
    kinds.insert(shot["hint"]["kind"].get<std::string>());
    EXPECT_GE(shot["latency_ms"].get<double>(), 0.0);
    if (shot["hint"]["kind"] == "horizontal" || shot["hint"]["kind"] == "replenish") {
      EXPECT_TRUE(shot["hint"]["azimuth_deg"].is_number()) << shot.dump();
      EXPECT_GT(shot["hint"]["distance"].get<double>(), 1.0) << shot.dump();
    }
  }
  EXPECT_TRUE(kinds.count("horizontal")) << r.out;
  EXPECT_TRUE(kinds.count("replenish") || kinds.count("complete")) << r.out;
  // The model, named as the input files, and the object volume.
  auto model = ReadSparseModel(tmp.Sub("s/model"));
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(static_cast<int>(model->images.size()), out.summary["registered"].get<int>());
  EXPECT_NE(model->FindImageByName("view_05.png"), nullptr);
  EXPECT_GT(model->points3D.size(), 500u);
  EXPECT_TRUE(ReadObjectVolume(tmp.Sub("s/model/object.json")).ok());
  // The session records every shot's outcome.
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  int registered = 0;
  for (const ShotRecord& shot : snapshot.shots) registered += shot.status == ShotStatus::kRegistered ? 1 : 0;
  EXPECT_EQ(registered, out.summary["registered"].get<int>());
  // A second replay into the same session is refused, pointing at resume.
  const RunResult again = RunViewsphere({"replay", tmp.Sub("walk"), "--session", tmp.Sub("s")}, WithTimeout(120));
  EXPECT_NE(again.exit_code, 0);
  EXPECT_NE(again.err.find("resume"), std::string::npos) << Describe(again);
}

TEST(LoopE2eTest, ReplayOfTempleSparseRingRegistersMoreThanColmapsThirteen) {
  const std::string temple = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets/middlebury_templeSparseRing";
  ASSERT_TRUE(fs::exists(temple + "/templeSR0001.png")) << "dataset missing: " << temple;
  TempDir tmp;
  // Only the images: the folder also holds the parameter files.
  fs::create_directories(tmp.Sub("temple"));
  for (int i = 1; i <= 16; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "templeSR%04d.png", i);
    fs::create_symlink(temple + "/" + name, tmp.Sub("temple/") + name);
  }
  // templeSR_par.txt's K in COLMAP's pixel convention (+0.5 on the principal point).
  const RunResult r = RunViewsphere({"replay", tmp.Sub("temple"), "--session", tmp.Sub("s"), "--json",
                                     "--camera-params", "PINHOLE 1520.4,1525.9,302.82,247.37", "--no-colmap"},
                                    WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_EQ(out.shots.size(), 16u);
  // COLMAP's exhaustive pipeline registers 13: templeSR0003, 0004 and 0014 see
  // too few model points for PnP and join from their two-view geometry.
  EXPECT_EQ(out.summary["registered"].get<int>(), 16) << Describe(r);
  for (const auto& shot : out.shots) {
    if (shot["status"] == "failed") {
      EXPECT_TRUE(shot["reason"].is_string()) << shot.dump();
    }
  }
  // In file order (not ring order) most shots first fail as too far; templeSR0009 matches its neighbours well
  // but sees too few of the model's points: lack of geometry, step back. The final retry registers them.
  const nlohmann::json& sparse = out.shots[8];
  EXPECT_EQ(sparse["file"], "templeSR0009.png");
  EXPECT_EQ(sparse["status"], "failed") << sparse.dump();
  EXPECT_EQ(sparse["triage"], "geometry") << sparse.dump();
  EXPECT_GE(sparse["inliers"].get<int>(), 30) << sparse.dump();
  EXPECT_EQ(sparse["hint"]["kind"], "step-back") << sparse.dump();
  EXPECT_EQ(out.shots[2]["triage"], "far") << out.shots[2].dump();
  EXPECT_FALSE(out.retries.empty());
}

TEST(LoopE2eTest, AShotFarFromAllOthersFailsAsFarWithARemedy) {
  TempDir tmp;
  std::vector<View> views = Ring(5, 20.0);
  // The far side, close up: nothing in common with the others (from farther
  // away, the table texture alone would still match across the object).
  views.push_back({200.0, 20.0, 1.5});
  RenderFolder(tmp.Sub("far"), views);
  const RunResult r = RunViewsphere(
      {"replay", tmp.Sub("far"), "--session", tmp.Sub("s"), "--json", "--camera-params", kCameraParams, "--no-colmap"},
      WithTimeout(180));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_EQ(out.shots.size(), 6u);
  EXPECT_EQ(out.shots[4]["status"], "registered") << out.shots[4].dump();
  const nlohmann::json& far = out.shots[5];
  EXPECT_EQ(far["status"], "failed") << far.dump();
  EXPECT_EQ(far["triage"], "far") << far.dump();
  EXPECT_NE(far["reason"].get<std::string>().find("closer"), std::string::npos) << far.dump();
  EXPECT_EQ(far["hint"]["kind"], "reshoot-closer") << far.dump();
}

// A fake colmap that crashes or hangs at the final bundle adjustment: a clear
// error, a non-zero exit, and the model of the in-process adjustment saved.
class FakeColmapTest : public ::testing::TestWithParam<std::string> {};

TEST_P(FakeColmapTest, FinalAdjustmentFailureKeepsTheModelAndTheSession) {
  TempDir tmp;
  RenderFolder(tmp.Sub("walk"), Ring(6, 20.0));
  const std::string fake = tmp.Sub("colmap");
  {
    std::ofstream script(fake);
    if (GetParam() == "crash")
      script << "#!/bin/sh\necho 'F1212 bundle_adjuster: Check failed' >&2\nkill -SEGV $$\n";
    else
      script << "#!/bin/sh\nexec sleep 120\n";
  }
  fs::permissions(fake, fs::perms::owner_all);
  const auto start = std::chrono::steady_clock::now();
  const RunResult r = RunViewsphere({"replay", tmp.Sub("walk"), "--session", tmp.Sub("s"), "--camera-params",
                                     kCameraParams, "--colmap-timeout", "3"},
                                    WithTimeout(180).Env("VIEWSPHERE_COLMAP", fake));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_NE(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.err.find("colmap"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("saved in"), std::string::npos) << Describe(r);
  if (GetParam() == "hang") {
    EXPECT_LT(seconds, 100.0) << "the hanging colmap was not stopped";
  }
  auto model = ReadSparseModel(tmp.Sub("s/model"));
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_GE(model->images.size(), 5u);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  EXPECT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  EXPECT_EQ(snapshot.shots.size(), 6u);
}

INSTANTIATE_TEST_SUITE_P(CrashAndHang, FakeColmapTest, ::testing::Values("crash", "hang"));

TEST(LoopE2eTest, SigkillDuringAnUpdateThenResumeContinuesWithEverySavedShot) {
  TempDir tmp;
  RenderFolder(tmp.Sub("walk"), Ring(10, 25.0));
  viewsphere_test::ChildProcess killed = viewsphere_test::StartViewsphere(
      {"replay", tmp.Sub("walk"), "--session", tmp.Sub("s"), "--json", "--camera-params", kCameraParams, "--no-colmap"},
      WithTimeout(240));
  // Kill it while it works on the fifth shot: four outcome lines are out.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  int lines = 0;
  while (lines < 4 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const std::string text = killed.OutSoFar();
    lines = static_cast<int>(std::count(text.begin(), text.end(), '\n'));
  }
  ASSERT_EQ(lines, 4) << killed.ErrSoFar();
  killed.Signal(SIGKILL);
  EXPECT_EQ(killed.Wait().exit_code, 128 + SIGKILL);

  const RunResult r = RunViewsphere({"resume", tmp.Sub("s"), "--json", "--no-colmap"}, WithTimeout(240));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_TRUE(out.summary.is_object()) << Describe(r);
  EXPECT_EQ(out.summary["shots"], 10) << Describe(r);
  EXPECT_GE(out.summary["registered"].get<int>(), 9) << Describe(r);
  // Every input file is in the session exactly once.
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  std::multiset<std::string> sources;
  for (const ShotRecord& shot : snapshot.shots) sources.insert(shot.source_name);
  EXPECT_EQ(sources.size(), 10u);
  for (int i = 0; i < 10; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "view_%02d.png", i);
    EXPECT_EQ(sources.count(name), 1u) << name;
  }
  auto model = ReadSparseModel(tmp.Sub("s/model"));
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(static_cast<int>(model->images.size()), out.summary["registered"].get<int>());
}

TEST(LoopE2eTest, DemoReachesCompletenessOnRealSfm) {
  TempDir tmp;
  const RunResult r = RunViewsphere({"demo", "--session", tmp.Sub("demo"), "--json", "--no-colmap", "--max-shots", "45"},
                                    WithTimeout(290));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_TRUE(out.summary.is_object()) << Describe(r);
  EXPECT_TRUE(out.summary["complete"].get<bool>()) << Describe(r);
  const int shots = out.summary["shots"].get<int>();
  EXPECT_LE(shots, 45);
  EXPECT_GE(out.summary["registered"].get<double>() / shots, 0.85) << Describe(r);
  EXPECT_TRUE(fs::exists(tmp.Sub("demo/model/images.bin")));
}

TEST(LoopE2eTest, CaptureShowsHintsAndCoverageAndKeepsItsShots) {
  TempDir tmp;
  // The synthetic camera does not move: the shots have no baseline.
  const RunResult r = RunViewsphere({"capture", "--camera", "synthetic:textured?width=320&height=240&msaa=1",
                                     "--session", tmp.Sub("s"), "--count", "3", "--interval", "0", "--no-colmap"},
                                    WithTimeout(120));
  EXPECT_NE(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("next: start"), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("coverage:"), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("shot 2"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("fewer than two shots registered"), std::string::npos) << Describe(r);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  EXPECT_EQ(snapshot.shots.size(), 3u);
  EXPECT_EQ(snapshot.shots[1].status, ShotStatus::kFailed);
  EXPECT_FALSE(snapshot.shots[1].reason.empty());
}

}  // namespace
}  // namespace viewsphere
