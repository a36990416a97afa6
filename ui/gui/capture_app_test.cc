// `viewsphere demo --script --screenshots`: the capture screen watching the
// demo's walk, checked on the screenshots' pixels against what the loop
// reported at that moment (the JSON beside each picture): the arrow points to
// the side the hint says, the faces have their certainties' colours, every
// shot's tile has its status colour, the complete signal appears, the feedback
// says upside down right after an upside-down shot (and nothing otherwise); and bad
// scripts are refused.
#include <csignal>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/session_store.h"
#include "guidance/icosahedron.h"
#include "tests/e2e_util.h"
#include "ui/gui/capture_screen.h"
#include "ui/gui/figures.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

using viewsphere_test::Describe;
using viewsphere_test::ReadText;
using viewsphere_test::RunResult;
using viewsphere_test::WithTimeout;

constexpr double kPi = 3.14159265358979323846;

Eigen::AlignedBox2d BoxOf(const nlohmann::json& j) {
  return Eigen::AlignedBox2d(Eigen::Vector2d(j[0].get<double>(), j[1].get<double>()),
                             Eigen::Vector2d(j[2].get<double>(), j[3].get<double>()));
}

Eigen::Vector3d Rgb(const cv::Mat& image, int col, int row) {
  const cv::Vec3b p = image.at<cv::Vec3b>(row, col);
  return Eigen::Vector3d(p[2], p[1], p[0]);
}

bool Near(const Eigen::Vector3d& pixel, const Eigen::Vector3i& rgb, double tolerance) {
  return (pixel - rgb.cast<double>()).cwiseAbs().maxCoeff() <= tolerance;
}

class CaptureAppTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string((fs::temp_directory_path() / ("vs_capture_app_" + std::to_string(::getpid()))).string());
    fs::remove_all(*root_);
    fs::create_directories(*root_);
    viewsphere_test::WriteBytes(*root_ + "/script.json", R"({"steps": [
      {"wait": "model", "moment": "before_move"},
      {"screenshot": "first_hint.png"},
      {"wait": "shots", "at_least": 6, "moment": "after_shot"},
      {"screenshot": "six.png"},
      {"wait": "shots", "at_least": 8, "moment": "before_move"},
      {"screenshot": "eight.png"},
      {"wait": "complete"},
      {"screenshot": "complete.png"}
    ]})");
    run_ = new RunResult(viewsphere_test::RunViewsphere(
        {"demo", "--session", *root_ + "/session", "--script", *root_ + "/script.json", "--screenshots",
         *root_ + "/shots"},
        WithTimeout(600)));
    ASSERT_EQ(run_->exit_code, 0) << Describe(*run_);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete run_;
  }
  static nlohmann::json Json(const std::string& name) {
    return nlohmann::json::parse(ReadText(*root_ + "/shots/" + name + ".json"));
  }
  static cv::Mat Png(const std::string& name) { return cv::imread(*root_ + "/shots/" + name + ".png"); }
  static std::string* root_;
  static RunResult* run_;
};
std::string* CaptureAppTest::root_ = nullptr;
RunResult* CaptureAppTest::run_ = nullptr;

TEST_F(CaptureAppTest, TheScriptRanToItsEnd) {
  EXPECT_NE(run_->out.find("screens: 4 drawn, 4 screenshots in " + *root_ + "/shots"), std::string::npos)
      << Describe(*run_);
  for (const char* name : {"first_hint", "six", "eight", "complete"}) {
    const cv::Mat image = Png(name);
    ASSERT_FALSE(image.empty()) << name;
    EXPECT_EQ(image.cols, 1280);
    EXPECT_EQ(image.rows, 720);
  }
}

// The arrow-coloured pixels of a screenshot lie on the side of the image
// centre that the hint's azimuth step says (the words above the image are that
// colour too: only the image's middle band counts).
void ExpectArrowOnTheHintsSide(const cv::Mat& image, const nlohmann::json& j, const std::string& name) {
  ASSERT_FALSE(image.empty()) << name;
  ASSERT_TRUE(j["arrow"]["valid"].get<bool>()) << name;
  ASSERT_FALSE(j["arrow"]["at_target"].get<bool>()) << name;
  const double step = j["hint"]["azimuth_step_deg"].get<double>();
  ASSERT_GT(std::abs(step), 5.0) << name;
  const Eigen::AlignedBox2d preview = BoxOf(j["preview"]);
  const Eigen::Vector2d middle = preview.center();
  double sum_x = 0.0;
  int n = 0;
  for (int row = static_cast<int>(middle.y() - 120); row < middle.y() + 120; ++row)
    for (int col = static_cast<int>(preview.min().x()); col < preview.max().x(); ++col)
      if (Near(Rgb(image, col, row), ArrowColor(), 12)) {
        sum_x += col + 0.5;
        ++n;
      }
  ASSERT_GT(n, 500) << name;
  const double offset = sum_x / n - middle.x();
  // The demo's camera is upright: "right around the object" (a positive step) is right in the image.
  if (step > 0) EXPECT_GT(offset, 25.0) << name << " step " << step;
  else EXPECT_LT(offset, -25.0) << name << " step " << step;
}

TEST_F(CaptureAppTest, TheArrowPointsToTheSideTheHintSays) {
  for (const char* name : {"first_hint", "eight"}) {
    EXPECT_EQ(Json(name)["drawn_in"], "offscreen");
    ExpectArrowOnTheHintsSide(Png(name), Json(name), name);
  }
}

// The demo's person holds the camera upright, in good light, at the hint's
// distance, except for their slips: right after a shot rejected as upside
// down the view is still upside down, and the screen says so in its colour
// (the seeded walk's sixth shot is one today); any other moment has no
// feedback at all.
TEST_F(CaptureAppTest, FeedbackSaysUpsideDownExactlyAfterAnUpsideDownShot) {
  int upside_down_moments = 0;
  for (const char* name : {"first_hint", "six", "eight", "complete"}) {
    const nlohmann::json j = Json(name);
    const nlohmann::json& last = j["shots"].back();
    const bool upside_down = last["status"] == "rejected" &&
                             last["reason"].get<std::string>().find("upside down") != std::string::npos;
    if (!upside_down) {
      EXPECT_EQ(j["feedback"], nlohmann::json::array()) << name;
      continue;
    }
    ++upside_down_moments;
    ASSERT_EQ(j["feedback"].size(), 1u) << name << ": " << j["feedback"];
    EXPECT_EQ(j["feedback"][0]["kind"], "upside-down") << name;
    const Eigen::AlignedBox2d line = BoxOf(j["feedback"][0]["line"]);
    const cv::Mat image = Png(name);
    int in_colour = 0;
    for (int row = static_cast<int>(line.min().y()); row < line.max().y(); ++row)
      for (int col = static_cast<int>(line.min().x()); col < line.max().x(); ++col)
        in_colour += Near(Rgb(image, col, row), FeedbackColor(), 30);
    EXPECT_GT(in_colour, 40) << name;
  }
  EXPECT_EQ(upside_down_moments, 1) << "the walk changed: pick the screenshot after an upside-down shot again";
}

// The tests that run commands of their own: a scratch folder, no shared walk.
class CaptureCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = (fs::temp_directory_path() / ("vs_capture_cmd_" + std::to_string(::getpid()))).string();
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  std::string root_;
};

using viewsphere_test::VirtualDisplay;

TEST_F(CaptureCommandTest, InAWindowTheScreenIsWhatTheWindowShows) {
  // A real GLFW window on a virtual X server; the screenshot is read back from the window.
  VirtualDisplay x;
  ASSERT_TRUE(x.Start()) << "Xvfb did not start (package xvfb)";
  const std::string script = root_ + "/window.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [
    {"wait": "shots", "at_least": 4, "moment": "before_move"},
    {"screenshot": "window.png"},
    {"key": "f"}
  ]})");
  const RunResult r = viewsphere_test::RunViewsphere(
      {"demo", "--gui", "--session", root_ + "/window_session", "--no-colmap", "--script", script, "--screenshots",
       root_ + "/window_shots"},
      WithTimeout(300).Env("DISPLAY", x.display()));
  // Finished early by the script's f: the walk is saved, not complete (exit 1).
  EXPECT_EQ(r.exit_code, 1) << Describe(r);
  EXPECT_NE(r.out.find("demo: 4 shots"), std::string::npos) << Describe(r);
  const nlohmann::json j = nlohmann::json::parse(ReadText(root_ + "/window_shots/window.json"));
  EXPECT_EQ(j["drawn_in"], "window");
  ExpectArrowOnTheHintsSide(cv::imread(root_ + "/window_shots/window.png"), j, "window");
  EXPECT_EQ(VerifySession(root_ + "/window_session").shots.size(), 4u);
  EXPECT_TRUE(fs::exists(root_ + "/window_session/model/images.bin"));
}

TEST_F(CaptureCommandTest, ClosingTheWindowMidSessionLosesNoShotAndResumeContinuesIt) {
  // The script's close is what the window's close button does: the capture ends
  // at once with every shot saved; `resume` then goes on with the same camera.
  VirtualDisplay x;
  ASSERT_TRUE(x.Start()) << "Xvfb did not start (package xvfb)";
  const std::string script = root_ + "/close.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [
    {"wait": "preview"}, {"key": " "}, {"wait": "outcomes", "at_least": 1}, {"close": true}
  ]})");
  const std::string session = root_ + "/closed_session";
  const RunResult r = viewsphere_test::RunViewsphere(
      {"capture", "--camera", "synthetic:textured?width=640&height=480&fps=20", "--session", session, "--no-colmap",
       "--gui", "--script", script},
      WithTimeout(300).Env("DISPLAY", x.display()));
  EXPECT_NE(r.out.find("1 shots saved in " + session), std::string::npos) << Describe(r);
  SessionSnapshot saved = VerifySession(session);
  ASSERT_TRUE(saved.status().ok()) << saved.status().ToString();
  ASSERT_EQ(saved.shots.size(), 1u);
  const std::string first_bytes = ReadText(session + "/" + saved.shots[0].file);

  viewsphere_test::ChildProcess resume = viewsphere_test::StartViewsphere({"resume", session, "--no-colmap"},
                                                                          WithTimeout(180));
  size_t shots = 1;
  for (int wait = 0; wait < 600 && shots < 2; ++wait) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const SessionSnapshot now = VerifySession(session);
    if (now.status().ok()) shots = now.shots.size();
  }
  resume.Signal(SIGINT);
  const RunResult resumed = resume.Wait();
  EXPECT_GE(shots, 2u) << Describe(resumed);
  const SessionSnapshot after = VerifySession(session);
  ASSERT_TRUE(after.status().ok()) << after.status().ToString();
  EXPECT_GE(after.shots.size(), 2u) << Describe(resumed);
  EXPECT_EQ(after.shots[0].file, saved.shots[0].file);
  EXPECT_TRUE(ReadText(session + "/" + after.shots[0].file) == first_bytes) << "the first shot's file changed";
}

TEST_F(CaptureCommandTest, WithoutADisplayTheWindowIsRefusedPointingToTheReport) {
  const RunResult r = viewsphere_test::RunViewsphere({"demo", "--gui", "--session", root_ + "/no_display"},
                                                     WithTimeout(60).Env("DISPLAY", "").Env("WAYLAND_DISPLAY", ""));
  EXPECT_EQ(r.exit_code, 3) << Describe(r);
  EXPECT_NE(r.err.find("no display for the window: DISPLAY is not set"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("viewsphere report DIR"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("--screenshots DIR"), std::string::npos) << Describe(r);
  EXPECT_FALSE(fs::exists(root_ + "/no_display"));
}

TEST_F(CaptureAppTest, TheIcosahedronHasTheLoopsCertainties) {
  const nlohmann::json j = Json("eight");
  const nlohmann::json& ico = j["icosahedron"];
  ViewCamera view;
  view.eye = Eigen::Vector3d(ico["eye"][0], ico["eye"][1], ico["eye"][2]);
  view.target = Eigen::Vector3d(ico["target"][0], ico["target"][1], ico["target"][2]);
  view.up = Eigen::Vector3d(ico["up"][0], ico["up"][1], ico["up"][2]);
  view.vertical_fov_deg = ico["vertical_fov_deg"];
  view.width = ico["width"];
  view.height = ico["height"];
  const Eigen::Vector2d origin = BoxOf(ico["box"]).min();
  const double az = j["hint"]["azimuth_deg"].get<double>() * kPi / 180.0;
  const double el = j["hint"]["elevation_deg"].get<double>() * kPi / 180.0;
  const Eigen::Vector3d target(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  const cv::Mat image = Png("eight");
  const Icosahedron icosahedron;
  int checked = 0;
  ASSERT_EQ(j["faces"].size(), 20u);
  for (const nlohmann::json& face_json : j["faces"]) {
    const int f = face_json["face"];
    const IcosahedronFace& face = icosahedron.face(f);
    const Eigen::Vector3d centroid = (icosahedron.vertices()[face.vertices[0]] +
                                      icosahedron.vertices()[face.vertices[1]] +
                                      icosahedron.vertices()[face.vertices[2]]) / 3.0;
    const Eigen::Vector3d toward_eye = (view.eye - centroid).normalized();
    if (face.normal.dot(toward_eye) < 0.4) continue;           // turned away
    if (face.normal.dot(view.eye.normalized()) > 0.93) continue;  // behind the camera marker
    if (face.normal.dot(target) > 0.93) continue;                 // behind the target marker
    const Eigen::Vector2d uv = origin + *view.Project(centroid);
    const Eigen::Vector3f expected = face_json["reachable"].get<bool>()
                                         ? CertaintyColor(face_json["certainty"].get<double>())
                                         : UnreachableColor();
    EXPECT_LT((Rgb(image, static_cast<int>(uv.x()), static_cast<int>(uv.y())) - 255.0 * expected.cast<double>())
                  .cwiseAbs().maxCoeff(), 6.0)
        << "face " << f << " certainty " << face_json["certainty"];
    ++checked;
  }
  EXPECT_GE(checked, 3);
}

TEST_F(CaptureAppTest, EveryShotHasATileInItsStatusColour) {
  for (const char* name : {"eight", "complete"}) {
    const nlohmann::json j = Json(name);
    const cv::Mat image = Png(name);
    ASSERT_GE(j["shots"].size(), 8u) << name;
    std::set<std::string> statuses;
    for (const nlohmann::json& shot : j["shots"]) {
      ASSERT_FALSE(shot["tile"].is_null()) << name << " shot " << shot["id"];
      const Eigen::AlignedBox2d tile = BoxOf(shot["tile"]);
      const ShotStatus status = *ParseShotStatus(shot["status"].get<std::string>());
      statuses.insert(shot["status"].get<std::string>());
      // The border (the thumbnail fills the inside): two pixels in from each edge.
      int border = 0, in_colour = 0;
      for (int col = static_cast<int>(tile.min().x()) + 1; col < tile.max().x() - 1; ++col)
        for (int row : {static_cast<int>(tile.min().y()) + 1, static_cast<int>(tile.max().y()) - 2}) {
          ++border;
          in_colour += Near(Rgb(image, col, row), StatusColor(status), 10);
        }
      EXPECT_GT(in_colour, 0.8 * border) << name << " shot " << shot["id"] << " " << shot["status"];
    }
    EXPECT_TRUE(statuses.count("registered")) << name;
  }
  // The session's shots end as the last screenshot showed them, but for what the final retry changed.
  const SessionSnapshot session = VerifySession(*root_ + "/session");
  const nlohmann::json j = Json("complete");
  ASSERT_EQ(session.shots.size(), j["shots"].size());
}

TEST_F(CaptureAppTest, TheCompleteSignalAppears) {
  const nlohmann::json j = Json("complete");
  EXPECT_TRUE(j["complete"].get<bool>());
  const cv::Mat image = Png("complete");
  const Eigen::AlignedBox2d banner = BoxOf(j["banner"]);
  int green = 0, all = 0;
  for (int row = static_cast<int>(banner.min().y()); row < banner.max().y(); ++row)
    for (int col = static_cast<int>(banner.min().x()); col < banner.max().x(); ++col) {
      ++all;
      green += Near(Rgb(image, col, row), WouldRegisterColor(), 25);
    }
  EXPECT_GT(green, 0.5 * all);
  // Earlier screens were not complete.
  EXPECT_FALSE(Json("first_hint")["complete"].get<bool>());
}

// The small 3D view shows the loop's model: a frustum per registered shot.
TEST_F(CaptureAppTest, TheModelViewHasAFrustumPerRegisteredShot) {
  for (const char* name : {"first_hint", "eight", "complete"}) {
    const nlohmann::json j = Json(name);
    int registered = 0;
    for (const nlohmann::json& shot : j["shots"]) registered += shot["status"] == "registered";
    ASSERT_FALSE(j["model_view"]["box"].is_null()) << name;
    EXPECT_EQ(j["model_view"]["cameras"].get<int>(), registered) << name;
    EXPECT_GT(j["model_view"]["points"].get<int>(), 0) << name;
  }
}

TEST_F(CaptureCommandTest, OverALiveCameraEachShotsOutcomeIsShown) {
  // `capture` with the screen offscreen: a static synthetic camera, two shots
  // taken with the Shoot key; the second is from the same spot and fails.
  const std::string script = root_ + "/live.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [
    {"wait": "preview"},
    {"key": " "},
    {"wait": "outcomes", "at_least": 1},
    {"key": " "},
    {"wait": "outcomes", "at_least": 2},
    {"screenshot": "live.png"},
    {"key": "f"}
  ]})");
  const RunResult r = viewsphere_test::RunViewsphere(
      {"capture", "--camera", "synthetic:textured?width=640&height=480&fps=20", "--session", root_ + "/live_session",
       "--no-colmap", "--script", script, "--screenshots", root_ + "/live_shots"},
      WithTimeout(300));
  // Two shots from one spot make no model: the capture says so (and keeps both).
  EXPECT_NE(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.err.find("no model: fewer than two shots registered"), std::string::npos) << Describe(r);
  EXPECT_NE(r.out.find("1 screenshots; 2 shots saved in " + root_ + "/live_session"), std::string::npos)
      << Describe(r);
  const nlohmann::json j = nlohmann::json::parse(ReadText(root_ + "/live_shots/live.json"));
  ASSERT_EQ(j["shots"].size(), 2u);
  EXPECT_EQ(j["shots"][1]["status"], "failed");
  EXPECT_NE(j["shots"][1]["reason"].get<std::string>().find("same spot"), std::string::npos) << j["shots"][1];
  const cv::Mat image = cv::imread(root_ + "/live_shots/live.png");
  ASSERT_FALSE(image.empty());
  for (const nlohmann::json& shot : j["shots"]) {
    const Eigen::AlignedBox2d tile = BoxOf(shot["tile"]);
    const ShotStatus status = *ParseShotStatus(shot["status"].get<std::string>());
    int border = 0, in_colour = 0;
    for (int col = static_cast<int>(tile.min().x()) + 1; col < tile.max().x() - 1; ++col) {
      ++border;
      in_colour += Near(Rgb(image, col, static_cast<int>(tile.min().y()) + 1), StatusColor(status), 10);
    }
    EXPECT_GT(in_colour, 0.8 * border) << shot;
  }
  // No model to localize against: the banner is grey, not a would/would-not.
  EXPECT_EQ(j["live"], nullptr);
  const SessionSnapshot session = VerifySession(root_ + "/live_session");
  ASSERT_EQ(session.shots.size(), 2u);
  EXPECT_EQ(session.shots[1].status, ShotStatus::kFailed);
}

TEST_F(CaptureCommandTest, OverALiveCameraUndoTakesTheLastShotBackOut) {
  // Three shots by the Shoot key, then Undo ('u'): the loop rebuilds the model from the first two and
  // the third tile turns to the removed colour; the session keeps its file, marked removed.
  const std::string script = root_ + "/undo.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [
    {"wait": "preview"},
    {"key": " "},
    {"wait": "outcomes", "at_least": 1},
    {"key": " "},
    {"wait": "outcomes", "at_least": 2},
    {"key": " "},
    {"wait": "outcomes", "at_least": 3},
    {"key": "u"},
    {"wait": "removals", "at_least": 1},
    {"screenshot": "undone.png"},
    {"key": "f"}
  ]})");
  const RunResult r = viewsphere_test::RunViewsphere(
      {"capture", "--camera", "synthetic:textured?width=640&height=480&fps=20", "--session", root_ + "/undo_session",
       "--no-colmap", "--script", script, "--screenshots", root_ + "/undo_shots"},
      WithTimeout(300));
  EXPECT_NE(r.out.find("1 screenshots; 3 shots saved in " + root_ + "/undo_session"), std::string::npos)
      << Describe(r);
  const nlohmann::json j = nlohmann::json::parse(ReadText(root_ + "/undo_shots/undone.json"));
  EXPECT_TRUE(j["can_remove_shots"].get<bool>());
  ASSERT_EQ(j["shots"].size(), 3u);
  EXPECT_EQ(j["shots"][2]["status"], "removed");
  EXPECT_EQ(j["shots"][2]["reason"], kRemovedByPersonReason);
  EXPECT_EQ(j["shots"][1]["status"], "failed") << "the rebuild's outcome of the second shot";
  EXPECT_EQ(j["last"]["status"], "removed");
  EXPECT_EQ(j["last"]["message"], "shot 3 removed; no model (fewer than two shots registered)");
  const cv::Mat image = cv::imread(root_ + "/undo_shots/undone.png");
  ASSERT_FALSE(image.empty());
  const Eigen::AlignedBox2d tile = BoxOf(j["shots"][2]["tile"]);
  int border = 0, in_colour = 0;
  for (int col = static_cast<int>(tile.min().x()) + 1; col < tile.max().x() - 1; ++col) {
    ++border;
    in_colour += Near(Rgb(image, col, static_cast<int>(tile.min().y()) + 1), StatusColor(ShotStatus::kRemoved), 10);
  }
  EXPECT_GT(in_colour, 0.8 * border);
  const SessionSnapshot session = VerifySession(root_ + "/undo_session");
  ASSERT_TRUE(session.status().ok()) << session.status().ToString();
  ASSERT_EQ(session.shots.size(), 3u);
  EXPECT_EQ(session.shots[2].status, ShotStatus::kRemoved);
  EXPECT_EQ(session.shots[2].reason, kRemovedByPersonReason);
  EXPECT_TRUE(fs::is_regular_file(fs::path(root_) / "undo_session" / ShotFileName(3)));
}

TEST_F(CaptureCommandTest, OverADimLiveCameraTheFeedbackSaysTooDark) {
  // The synthetic camera at a sixth of its gain: no model yet, so only the
  // picture is judged, and it is too dark.
  const std::string script = root_ + "/dim.json";
  viewsphere_test::WriteBytes(script, R"({"steps": [
    {"wait": "preview"},
    {"screenshot": "dim.png"},
    {"key": "f"}
  ]})");
  const RunResult r = viewsphere_test::RunViewsphere(
      {"capture", "--camera", "synthetic:textured?width=640&height=480&fps=20&gain=0.15", "--session",
       root_ + "/dim_session", "--no-colmap", "--script", script, "--screenshots", root_ + "/dim_shots"},
      WithTimeout(300));
  EXPECT_NE(r.out.find("1 screenshots; 0 shots saved"), std::string::npos) << Describe(r);
  const nlohmann::json j = nlohmann::json::parse(ReadText(root_ + "/dim_shots/dim.json"));
  ASSERT_EQ(j["feedback"].size(), 1u) << j["feedback"];
  EXPECT_EQ(j["feedback"][0]["kind"], "too-dark");
  EXPECT_EQ(j["feedback"][0]["message"], "too dark: add light or open the aperture");
}

TEST_F(CaptureCommandTest, BadScriptsAreRefusedNamingTheFileAndStep) {
  const std::string bad = root_ + "/bad.json";
  viewsphere_test::WriteBytes(bad, R"({"steps": [{"wait": "model"}, {"wait": "sunrise"}]})");
  RunResult r = viewsphere_test::RunViewsphere(
      {"demo", "--session", root_ + "/bad_session", "--script", bad, "--screenshots", root_ + "/bad_shots"},
      WithTimeout(60));
  EXPECT_EQ(r.exit_code, 4) << Describe(r);
  EXPECT_NE(r.err.find(bad + ": step 2: wait must be"), std::string::npos) << Describe(r);
  EXPECT_FALSE(fs::exists(root_ + "/bad_session"));
  // Screenshots without a folder.
  viewsphere_test::WriteBytes(bad, R"({"steps": [{"screenshot": "x.png"}]})");
  r = viewsphere_test::RunViewsphere({"demo", "--session", root_ + "/bad_session", "--script", bad},
                                     WithTimeout(60));
  EXPECT_EQ(r.exit_code, 2) << Describe(r);
  EXPECT_NE(r.err.find("--screenshots"), std::string::npos) << Describe(r);
  // A wait that never comes fails the run, after the session is saved.
  viewsphere_test::WriteBytes(bad, R"({"steps": [{"wait": "shots", "at_least": 500}]})");
  r = viewsphere_test::RunViewsphere(
      {"demo", "--session", root_ + "/short", "--max-shots", "4", "--no-colmap", "--script", bad}, WithTimeout(300));
  EXPECT_NE(r.exit_code, 0) << Describe(r);
  EXPECT_NE(r.err.find("GUI script step 1 (wait shots >= 500) never happened"), std::string::npos) << Describe(r);
  EXPECT_EQ(VerifySession(root_ + "/short").shots.size(), 4u);
}

}  // namespace
}  // namespace viewsphere
