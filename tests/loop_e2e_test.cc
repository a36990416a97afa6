// End to end: the guided loop commands (`replay`, `capture`, `resume`,
// `demo`) of the built executable on rendered folders of the synthetic world
// and on templeSparseRing: registrations, hints, triage, colmap failures and
// a SIGKILL in the middle of an SfM update.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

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
  // but sees too few of the model's points: lack of geometry, step back. Later registrations (a replay retries the
  // failed shots after each one) or the final retry register them.
  const nlohmann::json& sparse = out.shots[8];
  EXPECT_EQ(sparse["file"], "templeSR0009.png");
  EXPECT_EQ(sparse["status"], "failed") << sparse.dump();
  EXPECT_EQ(sparse["triage"], "geometry") << sparse.dump();
  EXPECT_GE(sparse["inliers"].get<int>(), 30) << sparse.dump();
  EXPECT_EQ(sparse["hint"]["kind"], "step-back") << sparse.dump();
  EXPECT_EQ(out.shots[2]["triage"], "far") << out.shots[2].dump();
  std::set<std::string> brought_in;
  for (const auto& shot : out.shots) {
    for (const auto& name : shot.value("also_registered", nlohmann::json::array())) brought_in.insert(name.get<std::string>());
  }
  for (const auto& retry : out.retries) brought_in.insert(retry.value("file", ""));
  EXPECT_TRUE(brought_in.count("templeSR0009.png")) << Describe(r);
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


// Every journal line and shot file of a session, by name: what "nothing saved
// is lost" compares before and after a command.
std::map<std::string, std::string> SessionBytes(const std::string& dir) {
  std::map<std::string, std::string> bytes;
  bytes["journal.jsonl"] = viewsphere_test::ReadText(dir + "/journal.jsonl");
  for (const auto& entry : fs::directory_iterator(dir + "/shots"))
    bytes["shots/" + entry.path().filename().string()] = viewsphere_test::ReadText(entry.path().string());
  return bytes;
}

// Unreadable files in the middle of a replayed folder: each is named with
// what to do, the exit status says some input was skipped, and every other
// file is a saved, processed shot.
TEST(LoopE2eTest, ReplaySkipsUnreadableFilesMidFolderNamingThemAndKeepsTheOthers) {
  TempDir tmp;
  const std::string walk = tmp.Sub("walk");
  RenderFolder(walk, Ring(6, 20.0));
  const std::string png = viewsphere_test::ReadText(walk + "/view_02.png");
  viewsphere_test::WriteBytes(walk + "/view_02b.png", png.substr(0, png.size() / 2));  // a copy cut short
  viewsphere_test::WriteBytes(walk + "/view_04x.jpg", "not an image, a text file\n");
  const RunResult r = RunViewsphere(
      {"replay", walk, "--session", tmp.Sub("s"), "--json", "--camera-params", kCameraParams, "--no-colmap"},
      WithTimeout(180));
  EXPECT_EQ(r.exit_code, 4) << Describe(r);  // kCorrupt: some input could not be read
  for (const char* bad : {"view_02b.png", "view_04x.jpg"}) {
    const size_t at = r.err.find(walk + "/" + bad);
    ASSERT_NE(at, std::string::npos) << bad << " not named\n" << Describe(r);
    const std::string line = r.err.substr(at, r.err.find('\n', at) - at);
    EXPECT_NE(line.find("remove or replace it"), std::string::npos) << line;
  }
  EXPECT_NE(r.err.find("2 input files could not be read and were skipped"), std::string::npos) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_EQ(out.shots.size(), 6u) << Describe(r);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(out.shots[i]["file"], "view_0" + std::to_string(i) + ".png");
  EXPECT_EQ(out.summary["shots"], 6) << Describe(r);
  const int registered = out.summary["registered"].get<int>();
  EXPECT_GE(registered, 5) << Describe(r);
  // The session holds the six good files, decodable, with the statuses the loop gave them.
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  ASSERT_EQ(snapshot.shots.size(), 6u);
  int registered_in_session = 0;
  for (size_t i = 0; i < snapshot.shots.size(); ++i) {
    EXPECT_EQ(snapshot.shots[i].source_name, "view_0" + std::to_string(i) + ".png");
    registered_in_session += snapshot.shots[i].status == ShotStatus::kRegistered ? 1 : 0;
    EXPECT_FALSE(cv::imread(tmp.Sub("s/") + snapshot.shots[i].file).empty()) << snapshot.shots[i].file;
  }
  EXPECT_EQ(registered_in_session, registered);
  auto model = ReadSparseModel(tmp.Sub("s/model"));
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(static_cast<int>(model->images.size()), registered);
}

// A replayed original made unreadable before `resume`: the catch-up warns,
// naming the file, and takes the session's own copy of that shot instead, so
// every shot registers again, numbered as the session numbers them, and
// nothing is lost: the journal only grows and every shot file is unchanged.
// The folder's damaged file is still reported (exit 4). With the file
// restored, the next resume is clean.
TEST(LoopE2eTest, ResumeWithADamagedReplayedOriginalTakesTheSessionsCopy) {
  TempDir tmp;
  const std::string walk = tmp.Sub("walk");
  RenderFolder(walk, Ring(6, 15.0));
  const std::string session = tmp.Sub("s");
  const RunResult first = RunViewsphere(
      {"replay", walk, "--session", session, "--json", "--camera-params", kCameraParams, "--no-colmap"},
      WithTimeout(180));
  ASSERT_EQ(first.exit_code, 0) << Describe(first);
  ASSERT_EQ(ParseJsonLines(first).summary["registered"], 6) << Describe(first);
  const std::map<std::string, std::string> before = SessionBytes(session);
  ASSERT_EQ(before.size(), 7u);  // the journal and six shots

  const std::string original = viewsphere_test::ReadText(walk + "/view_03.png");
  viewsphere_test::WriteBytes(walk + "/view_03.png", "damaged\n");
  const RunResult r = RunViewsphere({"resume", session, "--json", "--no-colmap"}, WithTimeout(180));
  EXPECT_EQ(r.exit_code, 4) << Describe(r);  // the folder's damaged file is reported as skipped input
  EXPECT_NE(r.err.find(walk + "/view_03.png"), std::string::npos) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  ASSERT_EQ(out.shots.size(), 6u) << Describe(r);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(out.shots[i]["shot"], i + 1) << out.shots[i].dump();
    EXPECT_EQ(out.shots[i]["file"], "view_0" + std::to_string(i) + ".png") << out.shots[i].dump();
  }
  EXPECT_EQ(out.shots[3]["status"], "registered") << out.shots[3].dump();
  EXPECT_NE(r.err.find("warning: cannot decode shot " + walk + "/view_03.png"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("using the session's copy shots/0004.jpg"), std::string::npos) << Describe(r);
  EXPECT_EQ(out.summary["shots"], 6) << Describe(r);
  EXPECT_EQ(out.summary["registered"], 6) << Describe(r);
  // Nothing saved is lost: the old journal is a prefix of the new one, the shot files are the same bytes.
  const std::map<std::string, std::string> after = SessionBytes(session);
  ASSERT_EQ(after.size(), before.size());
  EXPECT_EQ(after.at("journal.jsonl").compare(0, before.at("journal.jsonl").size(), before.at("journal.jsonl")), 0)
      << "the journal was rewritten, not appended to";
  for (const auto& [name, bytes] : before) {
    if (name != "journal.jsonl") {
      EXPECT_TRUE(after.at(name) == bytes) << name << " changed";
    }
  }
  const SessionSnapshot snapshot = VerifySession(session);
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  ASSERT_EQ(snapshot.shots.size(), 6u);
  EXPECT_EQ(snapshot.shots[3].status, ShotStatus::kRegistered) << snapshot.shots[3].reason;

  viewsphere_test::WriteBytes(walk + "/view_03.png", original);
  const RunResult again = RunViewsphere({"resume", session, "--json", "--no-colmap"}, WithTimeout(180));
  ASSERT_EQ(again.exit_code, 0) << Describe(again);
  EXPECT_EQ(ParseJsonLines(again).summary["registered"], 6) << Describe(again);
  EXPECT_EQ(VerifySession(session).shots.at(3).status, ShotStatus::kRegistered);
}

// A shot inside the session made unreadable: `resume` refuses before any
// work, names the file and what to do, and changes nothing.
TEST(LoopE2eTest, ResumeRefusesADamagedSessionShotAndChangesNothing) {
  TempDir tmp;
  const std::string walk = tmp.Sub("walk");
  RenderFolder(walk, Ring(4, 20.0));
  const std::string session = tmp.Sub("s");
  const RunResult first = RunViewsphere(
      {"replay", walk, "--session", session, "--camera-params", kCameraParams, "--no-colmap"}, WithTimeout(180));
  ASSERT_EQ(first.exit_code, 0) << Describe(first);
  viewsphere_test::WriteBytes(session + "/shots/0002.jpg", "damaged\n");
  const std::set<std::string> files = viewsphere_test::FilesBelow(session);
  const std::map<std::string, std::string> before = SessionBytes(session);
  const std::string manifest = viewsphere_test::ReadText(session + "/session.json");
  const RunResult r = RunViewsphere({"resume", session, "--no-colmap"}, WithTimeout(120));
  EXPECT_EQ(r.exit_code, 4) << Describe(r);
  EXPECT_NE(r.err.find("shots/0002.jpg does not decode"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("restore it from a backup"), std::string::npos) << Describe(r);
  EXPECT_EQ(r.out.find("resuming"), std::string::npos) << "it started work on a damaged session\n" << Describe(r);
  EXPECT_EQ(viewsphere_test::FilesBelow(session), files);
  EXPECT_TRUE(SessionBytes(session) == before) << "the journal or a shot changed";
  EXPECT_EQ(viewsphere_test::ReadText(session + "/session.json"), manifest);
}

// `replay` where no colmap can be found: the in-process engine needs none, so
// every shot registers and its model is written; only the final COLMAP
// adjustment fails, with an error naming colmap and what to install, and a
// non-zero exit. With --no-colmap the same replay succeeds.
TEST(LoopE2eTest, ReplayWithoutColmapOnPathKeepsTheEngineModelAndSaysWhatToInstall) {
  TempDir tmp;
  RenderFolder(tmp.Sub("walk"), Ring(6, 20.0));
  // This PATH without the folders that hold a colmap (and no VIEWSPHERE_COLMAP).
  std::string path;
  std::istringstream dirs(std::getenv("PATH") ? std::getenv("PATH") : "");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty() || fs::exists(dir + "/colmap")) continue;
    path += (path.empty() ? "" : ":") + dir;
  }
  if (path.empty()) path = tmp.Sub("empty-bin");
  const viewsphere_test::RunOptions no_colmap = WithTimeout(180).Env("PATH", path).Env("VIEWSPHERE_COLMAP", "");
  const RunResult probe = viewsphere_test::RunProcess({"/bin/sh", "-c", "command -v colmap"}, no_colmap);
  ASSERT_NE(probe.exit_code, 0) << "colmap is still reachable: " << Describe(probe);

  const RunResult r = RunViewsphere(
      {"replay", tmp.Sub("walk"), "--session", tmp.Sub("s"), "--json", "--camera-params", kCameraParams}, no_colmap);
  EXPECT_EQ(r.exit_code, 3) << Describe(r);  // kUnavailable
  EXPECT_NE(r.err.find("colmap not found on PATH"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("install Debian's colmap package"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("saved in " + tmp.Sub("s/model")), std::string::npos) << Describe(r);
  const ReplayOutput out = ParseJsonLines(r);
  EXPECT_EQ(out.shots.size(), 6u) << Describe(r);
  const int registered = out.summary["registered"].get<int>();
  EXPECT_GE(registered, 5) << Describe(r);
  EXPECT_NE(out.summary.value("error", std::string()).find("colmap not found on PATH"), std::string::npos) << Describe(r);
  auto model = ReadSparseModel(tmp.Sub("s/model"));
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(static_cast<int>(model->images.size()), registered);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  EXPECT_EQ(snapshot.shots.size(), 6u);

  const RunResult engine_only = RunViewsphere({"replay", tmp.Sub("walk"), "--session", tmp.Sub("s2"), "--json",
                                               "--camera-params", kCameraParams, "--no-colmap"},
                                              no_colmap);
  ASSERT_EQ(engine_only.exit_code, 0) << Describe(engine_only);
  const ReplayOutput engine = ParseJsonLines(engine_only);
  EXPECT_EQ(engine.summary["registered"], registered) << Describe(engine_only);
  EXPECT_FALSE(engine.summary.contains("error")) << Describe(engine_only);
  EXPECT_TRUE(ReadSparseModel(tmp.Sub("s2/model")).ok());
}

const std::string kSmallSyntheticCamera = "synthetic:textured?width=320&height=240&msaa=1";

// `capture --keys`: a shot for each space or enter read from stdin, none for
// other keys, q stops (the session is saved, resume is named). Without keys
// (stdin at its end at once) no shot is taken and no session is made.
TEST(LoopE2eTest, CaptureKeysShootsOnSpaceAndEnterAndStopsOnQ) {
  TempDir tmp;
  const std::string keys = tmp.Sub("keys");
  viewsphere_test::WriteBytes(keys, "x \nxyq  ");  // two shoot keys, then q; the spaces after q are never read
  const RunResult r = RunViewsphere({"capture", "--camera", kSmallSyntheticCamera, "--session", tmp.Sub("s"), "--keys",
                                     "--no-colmap"},
                                    WithTimeout(120).Stdin(keys));
  // The synthetic camera does not move: one shot waits, the other has no baseline.
  EXPECT_EQ(r.exit_code, 1) << Describe(r);
  EXPECT_NE(r.err.find("shot 1 saved shots/0001.jpg"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("shot 2 saved shots/0002.jpg"), std::string::npos) << Describe(r);
  EXPECT_EQ(r.err.find("shot 3 saved"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("stopped early; the session is saved, continue it with `viewsphere resume " + tmp.Sub("s")),
            std::string::npos)
      << Describe(r);
  EXPECT_NE(r.out.find("shot 2 0002.jpg: failed"), std::string::npos) << Describe(r);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  EXPECT_EQ(snapshot.shots.size(), 2u);

  const RunResult no_keys = RunViewsphere(
      {"capture", "--camera", kSmallSyntheticCamera, "--session", tmp.Sub("none"), "--keys", "--no-colmap"},
      WithTimeout(120));
  EXPECT_EQ(no_keys.exit_code, 3) << Describe(no_keys);
  EXPECT_NE(no_keys.err.find("gave no shot"), std::string::npos) << Describe(no_keys);
  EXPECT_FALSE(SessionStore::Exists(tmp.Sub("none")));
}

// `capture --auto`: until a model exists there is nothing to localize the
// preview against, so the trigger shoots on the interval; a static camera
// never makes a model (no baseline), so it shoots on the interval to --count.
// (At the hint, the trigger's decision is guidance/auto_shoot_test.cc.)
TEST(LoopE2eTest, CaptureAutoShootsOnTheIntervalUntilThereIsAModel) {
  TempDir tmp;
  const RunResult r = RunViewsphere({"capture", "--camera", kSmallSyntheticCamera + "&fps=20", "--session",
                                     tmp.Sub("s"), "--auto", "--interval", "0.4", "--count", "3", "--no-colmap"},
                                    WithTimeout(120));
  EXPECT_EQ(r.exit_code, 1) << Describe(r);  // no model from one place
  EXPECT_NE(r.err.find("shot 3/3 saved shots/0003.jpg"), std::string::npos) << Describe(r);
  EXPECT_EQ(r.err.find("shot 4"), std::string::npos) << Describe(r);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  ASSERT_EQ(snapshot.shots.size(), 3u);
  // The camera gives 20 frames a second; the trigger takes one per 0.4 s.
  for (size_t i = 1; i < snapshot.shots.size(); ++i) {
    const double gap_s = 1e-9 * static_cast<double>(snapshot.shots[i].timestamp_ns - snapshot.shots[i - 1].timestamp_ns);
    EXPECT_GE(gap_s, 0.35) << "shots " << i << " and " << i + 1;
  }

  const RunResult bad = RunViewsphere({"capture", "--camera", kSmallSyntheticCamera, "--session", tmp.Sub("bad"),
                                       "--auto", "--auto-tolerance", "0", "--no-colmap"},
                                      WithTimeout(60));
  EXPECT_EQ(bad.exit_code, 2) << Describe(bad);
  EXPECT_NE(bad.err.find("auto-shoot tolerance must be in (0, 180]"), std::string::npos) << Describe(bad);
  EXPECT_FALSE(SessionStore::Exists(tmp.Sub("bad")));
}

// The object's centre, as the demo's world places it (default seed).
Eigen::Vector3d DemoObjectCenter() {
  const SyntheticWorld world{SyntheticSceneOptions()};
  return world.ObjectBounds().center();
}

// Azimuth and elevation (degrees) of every shot of DIR/demo_poses.jsonl, seen from the object centre.
std::vector<std::pair<double, double>> DemoShotDirections(const std::string& dir) {
  const Eigen::Vector3d center = DemoObjectCenter();
  std::vector<std::pair<double, double>> out;
  std::istringstream lines(viewsphere_test::ReadText(dir + "/demo_poses.jsonl"));
  for (std::string line; std::getline(lines, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    const auto& q = j.at("rotation_wxyz");
    const auto& t = j.at("translation");
    const Eigen::Quaterniond rotation(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), q[3].get<double>());
    const Eigen::Vector3d c =
        -(rotation.conjugate() * Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(), t[2].get<double>())) - center;
    out.emplace_back(std::atan2(c.y(), c.x()) * 180 / kPi, std::atan2(c.z(), std::hypot(c.x(), c.y())) * 180 / kPi);
  }
  return out;
}

const std::vector<std::string> kSmallDemo = {"--no-colmap", "--width", "320", "--height", "240", "--focal", "280"};

// `demo --ring`: the baseline ignores the hints and walks 10° steps at one
// elevation for the whole budget, and is not complete.
TEST(LoopE2eTest, DemoRingWalksTenDegreeStepsAtOneElevationAndMissesTheTop) {
  TempDir tmp;
  std::vector<std::string> args = {"demo", "--ring", "--session", tmp.Sub("ring"), "--max-shots", "10"};
  args.insert(args.end(), kSmallDemo.begin(), kSmallDemo.end());
  const RunResult r = RunViewsphere(args, WithTimeout(180));
  EXPECT_EQ(r.exit_code, 1) << Describe(r);  // not complete
  EXPECT_NE(r.out.find("demo: 10 shots, "), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find(" registered, not complete; session in " + tmp.Sub("ring")), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("Not complete: "), std::string::npos) << Describe(r);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("ring"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  EXPECT_EQ(snapshot.shots.size(), 10u);
  EXPECT_EQ(snapshot.header.options["app"]["guided"], false);
  // Where the person stood: shot i at azimuth 10 i, elevation 20, give or
  // take the simulated aim error (4° / 3° sigma) and the odd wrong-way slip.
  const std::vector<std::pair<double, double>> directions = DemoShotDirections(tmp.Sub("ring"));
  ASSERT_EQ(directions.size(), 10u);
  int on_step = 0;
  for (size_t i = 0; i < directions.size(); ++i) {
    const double off = std::abs(std::remainder(directions[i].first - 10.0 * static_cast<double>(i), 360.0));
    EXPECT_LT(off, 30.0) << "shot " << i + 1 << " at azimuth " << directions[i].first;
    on_step += off < 12.0 ? 1 : 0;
    EXPECT_NEAR(directions[i].second, 20.0, 12.0) << "shot " << i + 1;
  }
  EXPECT_GE(on_step, 8);
}

// `demo --object weak-top`: the guided walk covers the object whose top is
// weakly textured: shots from above register, every reachable face is
// covered, and the session records the object.
TEST(LoopE2eTest, DemoWeakTopCoversTheWeakTopFromAbove) {
  TempDir tmp;
  std::vector<std::string> args = {"demo", "--object", "weak-top", "--session", tmp.Sub("weak"), "--max-shots", "45"};
  args.insert(args.end(), kSmallDemo.begin(), kSmallDemo.end());
  const RunResult r = RunViewsphere(args, WithTimeout(290));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("the object is completely covered"), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("registered, complete; session in " + tmp.Sub("weak")), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("Fill in top face"), std::string::npos) << "no hint toward the top\n" << Describe(r);
  // The last coverage line: every reachable face covered.
  const size_t at = r.out.rfind("coverage: ");
  ASSERT_NE(at, std::string::npos) << Describe(r);
  int covered = -1, reachable = -2;
  ASSERT_EQ(std::sscanf(r.out.c_str() + at, "coverage: %d/%d reachable faces covered", &covered, &reachable), 2);
  EXPECT_EQ(covered, reachable);
  EXPECT_GE(reachable, 10);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("weak"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  EXPECT_EQ(snapshot.header.camera.uri.rfind("synthetic:weak-top", 0), 0u) << snapshot.header.camera.uri;
  EXPECT_EQ(snapshot.header.options["app"]["object"], "weak-top");
  const std::vector<std::pair<double, double>> directions = DemoShotDirections(tmp.Sub("weak"));
  ASSERT_EQ(directions.size(), snapshot.shots.size());
  int registered_from_above = 0;
  for (size_t i = 0; i < directions.size(); ++i)
    registered_from_above += directions[i].second >= 40.0 && snapshot.shots[i].status == ShotStatus::kRegistered;
  EXPECT_GE(registered_from_above, 2) << "the weak top was not covered by registered shots from above";
}

// `demo --object plain`: a textureless object on the textured table. SfM
// registers the shots on the table's features but finds few points on the
// object; the coverage counts what the shots see (silhouette coverage, on
// for the plain object), says which faces only the silhouettes cover, and
// points to `segment` and `hull`.
TEST(LoopE2eTest, DemoPlainObjectIsCoveredBySilhouettesAndSaysSo) {
  TempDir tmp;
  std::vector<std::string> args = {"demo", "--object", "plain", "--session", tmp.Sub("plain"), "--max-shots", "45"};
  args.insert(args.end(), kSmallDemo.begin(), kSmallDemo.end());
  const RunResult r = RunViewsphere(args, WithTimeout(290));
  ASSERT_EQ(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.out.find("the object is completely covered"), std::string::npos) << Describe(r);
  const size_t at = r.out.rfind("coverage: ");
  ASSERT_NE(at, std::string::npos) << Describe(r);
  int covered = -1, reachable = -2, by_silhouettes = -3;
  ASSERT_EQ(std::sscanf(r.out.c_str() + at, "coverage: %d/%d reachable faces covered (%d by the silhouettes only)",
                        &covered, &reachable, &by_silhouettes),
            3)
      << Describe(r);
  EXPECT_EQ(covered, reachable);
  EXPECT_GE(by_silhouettes, 1);
  EXPECT_NE(r.out.find("SfM found too few points there"), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("viewsphere segment"), std::string::npos) << Describe(r);
  const SessionSnapshot snapshot = VerifySession(tmp.Sub("plain"));
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  EXPECT_EQ(snapshot.header.camera.uri.rfind("synthetic:plain", 0), 0u) << snapshot.header.camera.uri;
  EXPECT_EQ(snapshot.header.options["app"]["object"], "plain");
  EXPECT_EQ(snapshot.header.options["app"]["silhouettes"], true);
}

}  // namespace
}  // namespace viewsphere
