// End to end: the built `viewsphere record` and `viewsphere session info`,
// run as separate processes (tests/e2e_util.h), on the in-process Aravis fake camera
// and on replay folders with damaged files, a full disk and SIGKILLs.
#include <fcntl.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include "tests/e2e_util.h"
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace {

using namespace viewsphere_test;

namespace fs = std::filesystem;

// Timeouts of the runs (generous: the test machines are slow): `session info`
// reads a few files, `record` encodes up to 40 frames, the fake GigE camera
// grabs 3 to 5.
const RunOptions kInfoRun = WithTimeout(60);
const RunOptions kRecordRun = WithTimeout(120);
const RunOptions kFakeCameraRun = WithTimeout(60);

nlohmann::json SessionJson(const std::string& dir, int* exit_code = nullptr) {
  RunResult r = RunViewsphere({"session", "info", dir, "--json"}, kInfoRun);
  if (exit_code) *exit_code = r.exit_code;
  nlohmann::json j = nlohmann::json::parse(r.out, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << Describe(r);
  return j;
}

// A textured scene; frame i is a crop moved by i pixels (a slowly panning camera).
cv::Mat SceneFrame(int i, int width, int height, bool noisy = false) {
  static std::map<std::pair<int, int>, cv::Mat> scenes;
  cv::Mat& scene = scenes[{width, noisy ? -height : height}];
  if (scene.empty()) {
    scene.create(height + 40, width + 80, CV_8UC3);
    cv::RNG rng(11);
    rng.fill(scene, cv::RNG::UNIFORM, 40, 215);
    if (!noisy) cv::GaussianBlur(scene, scene, cv::Size(3, 3), 0.8);
  }
  return scene(cv::Rect(i % 80, 20, width, height)).clone();
}

// crc32 of PNG chunks (ISO 3309).
uint32_t Crc32(const std::string& bytes) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

std::string BigEndian32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}

// A PNG whose header claims width x height (and holds no real pixels).
std::string HugePng(uint32_t width, uint32_t height) {
  std::string ihdr = "IHDR" + BigEndian32(width) + BigEndian32(height) + std::string("\x08\x02\x00\x00\x00", 5);
  std::string png = "\x89PNG\r\n\x1a\n";
  png += BigEndian32(13) + ihdr + BigEndian32(Crc32(ihdr));
  std::string idat = "IDAT" + std::string("\x78\x9c\x03\x00\x00\x00\x00\x01", 8);
  png += BigEndian32(8) + idat + BigEndian32(Crc32(idat));
  png += BigEndian32(0) + std::string("IEND") + BigEndian32(Crc32("IEND"));
  return png;
}

// The "shots/NNNN.jpg" files `out` reports as saved.
std::set<std::string> SavedFiles(const std::string& out) {
  std::set<std::string> files;
  static const std::regex saved(R"(^shot \d+(/\d+)? saved (shots/\d+\.jpg))");
  std::istringstream lines(out);
  std::string line;
  // A line cut by a kill has no newline: only complete lines count.
  while (std::getline(lines, line)) {
    if (lines.eof()) break;
    std::smatch m;
    if (std::regex_search(line, m, saved)) files.insert(m[2]);
  }
  return files;
}

// Waits until `recorder` has printed a complete "shot ... saved" line (true), or
// for a minute (false).
bool WaitForASavedShot(const ChildProcess& recorder) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (SavedFiles(recorder.OutSoFar()).empty()) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

std::set<std::string> SessionFiles(const nlohmann::json& j) {
  std::set<std::string> files;
  for (const auto& s : j["shots"]) files.insert(s["file"].get<std::string>());
  return files;
}

TEST(RecordE2eTest, FakeCameraRecordsAndResumes) {
  TempDir tmp;
  const std::string dir = tmp.Sub("fake");
  // The fake camera's test pattern scrolls by ~40 px a frame: let the motion test pass it.
  RunResult first = RunViewsphere({"record", "--camera", "aravis:Fake_1", "--session", dir, "--count", "5",
                                   "--interval", "0.05", "--width", "640", "--height", "480", "--max-motion", "1000"},
                                  kFakeCameraRun);
  ASSERT_EQ(first.exit_code, 0) << Describe(first);
  EXPECT_NE(first.out.find("shot 5/5 saved shots/0005.jpg"), std::string::npos) << Describe(first);
  EXPECT_NE(first.out.find("recorded 5 shots"), std::string::npos) << Describe(first);
  nlohmann::json a = SessionJson(dir);
  EXPECT_EQ(a["ok"], true);
  EXPECT_EQ(a["shot_count"], 5);
  EXPECT_EQ(a["camera"]["uri"], "aravis:Fake_1");
  EXPECT_EQ(a["shots"][0]["width"], 640);

  RunResult second = RunViewsphere({"record", "--camera", "aravis:Fake_1", "--session", dir, "--count", "3",
                                    "--interval", "0.05", "--width", "640", "--height", "480", "--max-motion", "1000",
                                    "--camera-params", "PINHOLE 600,600,320,240"},
                                   kFakeCameraRun);
  ASSERT_EQ(second.exit_code, 0) << Describe(second);
  EXPECT_NE(second.out.find("continuing session"), std::string::npos);
  EXPECT_NE(second.out.find("shot 8/8 saved shots/0008.jpg"), std::string::npos) << Describe(second);
  nlohmann::json b = SessionJson(dir);
  EXPECT_EQ(b["ok"], true);
  ASSERT_EQ(b["shot_count"], 8);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(b["shots"][i]["checksum"], a["shots"][i]["checksum"]);
  // The first run had no intrinsics; the second adds them (and says the earlier shots lack them).
  EXPECT_EQ(a["intrinsics"], nullptr);
  EXPECT_EQ(b["intrinsics"]["source"], "user");
  EXPECT_NE(second.err.find("saved without these intrinsics"), std::string::npos) << Describe(second);

  // Text form names the camera and every shot.
  RunResult text = RunViewsphere({"session", "info", dir}, kInfoRun);
  EXPECT_EQ(text.exit_code, 0) << Describe(text);
  EXPECT_NE(text.out.find("aravis:Fake_1"), std::string::npos);
  EXPECT_NE(text.out.find("shots/0008.jpg"), std::string::npos);
}

TEST(RecordE2eTest, ReplayFolderWithBadFiles) {
  TempDir tmp;
  const std::string input = tmp.Sub("input");
  fs::create_directories(input);
  for (int i = 0; i < 4; ++i)
    ASSERT_TRUE(cv::imwrite(input + "/good_" + std::to_string(i) + ".jpg", SceneFrame(i, 320, 240)));
  WriteBytes(input + "/bad_empty.jpg", "");
  std::string jpeg = ReadText(input + "/good_0.jpg");
  WriteBytes(input + "/bad_cut.jpg", jpeg.substr(0, jpeg.size() * 6 / 10));
  WriteBytes(input + "/bad_text.jpg", "this is a text file, not a JPEG\n");
  WriteBytes(input + "/bad_huge.png", HugePng(100000, 100000));

  const std::string dir = tmp.Sub("replayed");
  RunResult r = RunViewsphere({"record", "--camera", "folder:" + input, "--session", dir}, kRecordRun);
  EXPECT_NE(r.exit_code, 0) << Describe(r);
  for (const char* bad : {"bad_empty.jpg", "bad_cut.jpg", "bad_text.jpg", "bad_huge.png"})
    EXPECT_NE(r.err.find(bad), std::string::npos) << bad << " not named\n" << Describe(r);
  for (const char* good : {"good_0.jpg", "good_3.jpg"}) EXPECT_NE(r.out.find(good), std::string::npos) << Describe(r);

  int code = -1;
  nlohmann::json j = SessionJson(dir, &code);
  EXPECT_EQ(code, 0);
  EXPECT_EQ(j["ok"], true);
  ASSERT_EQ(j["shot_count"], 4);
  std::set<std::string> sources;
  for (const auto& s : j["shots"]) sources.insert(s["source_name"].get<std::string>());
  EXPECT_EQ(sources, (std::set<std::string>{"good_0.jpg", "good_1.jpg", "good_2.jpg", "good_3.jpg"}));
  EXPECT_EQ(j["intrinsics"], nullptr);
  EXPECT_NE(r.out.find("no intrinsics: COLMAP will guess the focal length"), std::string::npos);
}

TEST(RecordE2eTest, SessionInfoReportsDamage) {
  TempDir tmp;
  const std::string input = tmp.Sub("input");
  fs::create_directories(input);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(cv::imwrite(input + "/f" + std::to_string(i) + ".jpg", SceneFrame(i, 320, 240)));
  const std::string dir = tmp.Sub("s");
  RunResult r = RunViewsphere({"record", "--camera", "folder:" + input, "--session", dir, "--camera-params",
                          "PINHOLE 300,300,160,120"}, kRecordRun);
  ASSERT_EQ(r.exit_code, 0) << Describe(r);

  fs::remove(dir + "/shots/0002.jpg");
  RunResult info = RunViewsphere({"session", "info", dir}, kInfoRun);
  EXPECT_NE(info.exit_code, 0) << Describe(info);
  EXPECT_NE(info.err.find("shots/0002.jpg"), std::string::npos) << Describe(info);
  int code = 0;
  nlohmann::json j = SessionJson(dir, &code);
  EXPECT_NE(code, 0);
  EXPECT_EQ(j["ok"], false);

  // Recording into it refuses too, naming the file, and changes nothing.
  RunResult again = RunViewsphere({"record", "--camera", "folder:" + input, "--session", dir}, kRecordRun);
  EXPECT_NE(again.exit_code, 0);
  EXPECT_NE(again.err.find("shots/0002.jpg"), std::string::npos) << Describe(again);

  // A corrupt JPEG and a broken manifest.
  fs::copy_file(dir + "/shots/0001.jpg", dir + "/shots/0002.jpg");
  WriteBytes(dir + "/shots/0003.jpg", "garbage");
  RunResult corrupt = RunViewsphere({"session", "info", dir}, kInfoRun);
  EXPECT_NE(corrupt.exit_code, 0);
  EXPECT_NE(corrupt.err.find("shots/0002.jpg"), std::string::npos) << Describe(corrupt);  // checksum differs
  WriteBytes(dir + "/session.json", "{ not json");
  RunResult manifest = RunViewsphere({"session", "info", dir}, kInfoRun);
  EXPECT_NE(manifest.exit_code, 0);
  EXPECT_NE(manifest.err.find("session.json"), std::string::npos) << Describe(manifest);

  RunResult not_session = RunViewsphere({"session", "info", input}, kInfoRun);
  EXPECT_NE(not_session.exit_code, 0);
  EXPECT_NE(not_session.err.find("not a viewsphere session"), std::string::npos) << Describe(not_session);
}

TEST(RecordE2eTest, FullDiskGivesNoSpaceAndKeepsTheSession) {
  TempDir tmp;
  const std::string input = tmp.Sub("input");
  fs::create_directories(input);
  // Noise compresses badly: about 0.4 MB per 640x480 JPEG, so 2 MB fill fast.
  for (int i = 0; i < 12; ++i)
    ASSERT_TRUE(cv::imwrite(input + "/n" + std::to_string(i) + ".png", SceneFrame(i, 640, 480, /*noisy=*/true)));
  const std::string mount_point = tmp.Sub("small");
  fs::create_directories(mount_point);
  if (::mount("tmpfs", mount_point.c_str(), "tmpfs", 0, "size=2m") != 0) {
    const int err = errno;
    // Without mount rights the injected-ENOSPC unit tests cover this path.
    ASSERT_TRUE(err == EPERM || err == EACCES) << std::strerror(err);
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(err) << ")";
  }
  struct Unmount {
    std::string path;
    ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
  } unmount{mount_point};

  const std::string dir = mount_point + "/session";
  RunResult r =
      RunViewsphere({"record", "--camera", "folder:" + input, "--session", dir, "--jpeg-quality", "100"}, kRecordRun);
  EXPECT_EQ(r.exit_code, 5) << Describe(r);  // kNoSpace
  EXPECT_NE(r.err.find("no space left"), std::string::npos) << Describe(r);
  EXPECT_NE(r.err.find("--session"), std::string::npos) << Describe(r);
  std::set<std::string> saved = SavedFiles(r.out);
  EXPECT_GE(saved.size(), 1u) << Describe(r);
  EXPECT_LT(saved.size(), 12u);

  int code = -1;
  nlohmann::json j = SessionJson(dir, &code);
  EXPECT_EQ(code, 0) << j.dump(2);
  EXPECT_EQ(j["ok"], true);
  EXPECT_EQ(SessionFiles(j), saved);
  for (const std::string& file : saved) EXPECT_FALSE(cv::imread(dir + "/" + file).empty()) << file;
}

TEST(RecordE2eTest, SigkillAtRandomMomentsLosesNothingPrinted) {
  TempDir tmp;
  const std::string input = tmp.Sub("input");
  fs::create_directories(input);
  for (int i = 0; i < 40; ++i)
    ASSERT_TRUE(cv::imwrite(input + "/f" + std::to_string(100 + i) + ".jpg", SceneFrame(i, 640, 480)));
  const std::string dir = tmp.Sub("killed");
  std::mt19937 rng(4242);
  // Start-up alone (loading the executable) takes over a second on a loaded
  // machine, so delays counted from the start could all land before the first
  // save. Even kills count from the start (start-up, session open, journal
  // replay), odd ones from the first shot that recorder printed as saved (the
  // saves), so some kills come after printed shots however slow the machine.
  std::uniform_int_distribution<int> delay_ms(150, 1500);
  std::uniform_int_distribution<int> after_save_ms(0, 600);
  std::set<std::string> printed;
  int killed_mid_run = 0;
  for (int kill = 0; kill < 6; ++kill) {
    SCOPED_TRACE("kill " + std::to_string(kill));
    ChildProcess recorder = StartViewsphere({"record", "--camera", "folder:" + input, "--session", dir}, kRecordRun);
    if (kill % 2 == 1) {
      ASSERT_TRUE(WaitForASavedShot(recorder)) << "the recorder printed no saved shot\n" << recorder.ErrSoFar();
      std::this_thread::sleep_for(std::chrono::milliseconds(after_save_ms(rng)));
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
    }
    recorder.Signal(SIGKILL);
    const RunResult killed = recorder.Wait();
    int code = killed.exit_code;
    std::set<std::string> now = SavedFiles(killed.out);
    printed.insert(now.begin(), now.end());
    if (code == 128 + SIGKILL) ++killed_mid_run;
    if (code != 128 + SIGKILL) {
      // It finished before the kill: then it must have succeeded.
      EXPECT_EQ(code, 0) << killed.err;
    }
    if (!fs::exists(dir + "/session.json")) {
      EXPECT_TRUE(printed.empty());
      continue;
    }
    int info_code = -1;
    nlohmann::json j = SessionJson(dir, &info_code);
    ASSERT_EQ(info_code, 0) << j.dump(2);
    std::set<std::string> present = SessionFiles(j);
    for (const std::string& file : printed) EXPECT_TRUE(present.count(file)) << file << " was printed as saved";
  }
  EXPECT_FALSE(printed.empty()) << "no kill came after a saved shot";
  EXPECT_GE(killed_mid_run, 2) << "the recorders finished before the kills";

  // SIGINT finishes cleanly with the summary. It is sent once a shot is
  // saved: then the handler is installed (a SIGINT during start-up would end
  // the process by default), and at 10 fps most of the 40 frames are still to come.
  ChildProcess interrupted =
      StartViewsphere({"record", "--camera", "folder:" + input + "?fps=10", "--session", dir}, kRecordRun);
  ASSERT_TRUE(WaitForASavedShot(interrupted)) << "the recorder printed no saved shot\n" << interrupted.ErrSoFar();
  interrupted.Signal(SIGINT);
  const RunResult stopped = interrupted.Wait();
  EXPECT_EQ(stopped.exit_code, 0) << stopped.err;
  EXPECT_NE(stopped.out.find("stopped early, the session is saved"), std::string::npos) << stopped.out;
  nlohmann::json j = SessionJson(dir);
  EXPECT_EQ(j["ok"], true);
  EXPECT_TRUE(j["problems"].empty()) << j["problems"].dump(2);
}

TEST(RecordE2eTest, MissingDeviceAndBusySession) {
  TempDir tmp;
  RunResult missing =
      RunViewsphere({"record", "--camera", "aravis:NoSuchCamera_9", "--session", tmp.Sub("s")}, kRecordRun);
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.err.find("NoSuchCamera_9"), std::string::npos) << Describe(missing);
  EXPECT_FALSE(fs::exists(tmp.Sub("s/session.json")));

  RunResult bad_folder =
      RunViewsphere({"record", "--camera", "folder:" + tmp.Sub("nowhere"), "--session", tmp.Sub("s")}, kRecordRun);
  EXPECT_NE(bad_folder.exit_code, 0);
  EXPECT_NE(bad_folder.err.find("nowhere"), std::string::npos) << Describe(bad_folder);

  // A second recorder on a session being recorded is refused.
  const std::string input = tmp.Sub("input");
  fs::create_directories(input);
  for (int i = 0; i < 30; ++i) ASSERT_TRUE(cv::imwrite(input + "/f" + std::to_string(i) + ".jpg", SceneFrame(i, 320, 240)));
  const std::string dir = tmp.Sub("busy");
  ChildProcess first =
      StartViewsphere({"record", "--camera", "folder:" + input + "?fps=5", "--session", dir}, kRecordRun);
  for (int i = 0; i < 200 && !fs::exists(dir + "/session.json"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  RunResult second = RunViewsphere({"record", "--camera", "folder:" + input, "--session", dir}, kRecordRun);
  EXPECT_NE(second.exit_code, 0) << Describe(second);
  EXPECT_NE(second.err.find("being written by another recorder"), std::string::npos) << Describe(second);
  EXPECT_NE(second.err.find(dir), std::string::npos) << Describe(second);
  first.Signal(SIGTERM);
  const RunResult terminated = first.Wait();
  EXPECT_EQ(terminated.exit_code, 0) << terminated.err;
  nlohmann::json j = SessionJson(dir);
  EXPECT_EQ(j["ok"], true);
}

}  // namespace
