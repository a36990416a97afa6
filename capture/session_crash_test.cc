// Crash safety of the session store: a child process records shots and
// reports each acknowledged id through a pipe; the parent SIGKILLs it at a
// random moment (so kills land in every phase of a save: encoding, temp file
// write, fsync, rename, journal append, manifest rewrite, open/replay) and
// then checks that every acknowledged shot survived.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/session_store.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;

SessionHeader CrashHeader() {
  SessionHeader h;
  h.camera.uri = "aravis:Fake_1";
  h.camera.backend = "aravis";
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 256;
  k.height = 192;
  k.params = {300.0, 300.0, 128.0, 96.0};
  k.source = "user";
  h.intrinsics = k;
  return h;
}

// Runs in the child: records shots until killed. Never returns.
[[noreturn]] void RecordUntilKilled(const std::string& dir, int ack_fd, uint32_t seed) {
  SessionStoreOptions options;
  options.checkpoint_every = 3;  // frequent manifest rewrites, so kills hit them too
  auto store = SessionStore::OpenOrCreate(dir, CrashHeader(), options);
  if (!store.ok()) _exit(2);
  cv::Mat image(192, 256, CV_8UC3);
  std::mt19937 rng(seed);
  for (int n = 0; n < 100000; ++n) {
    for (int y = 0; y < image.rows; ++y)
      for (int x = 0; x < image.cols; ++x)
        image.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(x + n), static_cast<uint8_t>(y * 3),
                                              static_cast<uint8_t>(rng() & 0xff));
    ShotInput in;
    in.image = image;
    in.timestamp_ns = n;
    ShotRecord saved;
    if (!(*store)->AddShot(in, &saved).ok()) _exit(3);
    int32_t id = saved.id;
    if (::write(ack_fd, &id, sizeof(id)) != sizeof(id)) _exit(4);
    if (n % 4 == 3 && !(*store)->UpdateShotStatus(saved.id, ShotStatus::kRegistered, "").ok()) _exit(5);
  }
  _exit(0);
}

struct KillResult {
  std::set<int> acknowledged;
  int exit_code = -1;  // child exit code if it exited instead of being killed
};

KillResult RunAndKill(const std::string& dir, int delay_ms, uint32_t seed) {
  int fds[2];
  EXPECT_EQ(::pipe(fds), 0);
  pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    RecordUntilKilled(dir, fds[1], seed);
  }
  ::close(fds[1]);
  std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
  ::kill(pid, SIGKILL);
  int wstatus = 0;
  ::waitpid(pid, &wstatus, 0);
  KillResult result;
  if (WIFEXITED(wstatus)) result.exit_code = WEXITSTATUS(wstatus);
  int32_t id;
  while (::read(fds[0], &id, sizeof(id)) == sizeof(id)) result.acknowledged.insert(id);
  ::close(fds[0]);
  return result;
}

std::vector<std::string> TempFiles(const std::string& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().extension() == ".tmp") found.push_back(e.path().string());
  return found;
}

TEST(SessionCrashTest, AcknowledgedShotsSurviveSigkillAtRandomMoments) {
  constexpr int kTrials = 50;
  // Every other trial kills a second recorder that resumed the session the
  // first one left behind (kills during journal replay and repair).
  const auto rounds_of = [](int trial) { return trial % 2 == 0 ? 2 : 1; };
  std::mt19937 rng(20240501u);
  std::uniform_int_distribution<int> delay_ms(0, 300);
  std::string base = ::testing::TempDir() + "session_crash_test_XXXXXX";
  ASSERT_NE(::mkdtemp(base.data()), nullptr);

  const auto start = std::chrono::steady_clock::now();
  int kills = 0;
  int interrupted = 0;  // kills that left a temp file, torn line or unacknowledged shot behind
  int total_acknowledged = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const std::string dir = base + "/trial" + std::to_string(trial);
    std::set<int> acknowledged;
    for (int round = 0; round < rounds_of(trial); ++round) {
      SCOPED_TRACE("trial " + std::to_string(trial) + " round " + std::to_string(round));
      KillResult killed = RunAndKill(dir, delay_ms(rng), rng());
      ++kills;
      ASSERT_EQ(killed.exit_code, -1) << "the recorder failed instead of being killed";
      acknowledged.insert(killed.acknowledged.begin(), killed.acknowledged.end());
      total_acknowledged += static_cast<int>(killed.acknowledged.size());
      if (!SessionStore::Exists(dir)) {
        // Killed before the session was created: nothing can have been acknowledged.
        ASSERT_TRUE(acknowledged.empty());
        continue;
      }

      // Read-only first: what a crash left on disk.
      SessionSnapshot snap = VerifySession(dir);
      ASSERT_TRUE(snap.status().ok()) << snap.status().ToString();
      for (const SessionProblem& p : snap.problems) {
        EXPECT_FALSE(p.fatal) << p.message;
        ++interrupted;
      }
      std::set<int> present;
      for (const ShotRecord& shot : snap.shots) present.insert(shot.id);
      for (int id : acknowledged) {
        ASSERT_TRUE(present.count(id)) << "acknowledged shot " << id << " lost";
        cv::Mat decoded = cv::imread(dir + "/" + ShotFileName(id));
        ASSERT_FALSE(decoded.empty()) << ShotFileName(id) << " does not decode";
        EXPECT_EQ(decoded.cols, 256);
      }
      // Ids are dense: the first unacknowledged save may be present (its
      // journal line reached the disk just before the kill), never more
      // than one per kill.
      if (!snap.shots.empty()) {
        EXPECT_EQ(snap.shots.back().id, static_cast<int>(snap.shots.size()));
        EXPECT_LE(snap.shots.size(), acknowledged.size() + round + 1);
      }
      std::ifstream in(dir + "/session.json");
      std::stringstream text;
      text << in.rdbuf();
      nlohmann::json manifest = nlohmann::json::parse(text.str(), nullptr, false);
      ASSERT_FALSE(manifest.is_discarded()) << "session.json is not valid JSON";
      EXPECT_EQ(manifest["format"], "viewsphere-session");

      // Opening for writing repairs the leftovers.
      auto store = SessionStore::Open(dir, {});
      ASSERT_TRUE(store.ok()) << store.status().ToString();
      EXPECT_TRUE(TempFiles(dir).empty());
      EXPECT_EQ((*store)->shots().size(), snap.shots.size());
      ASSERT_TRUE((*store)->Close().ok());
      EXPECT_TRUE(VerifySession(dir).problems.empty());
    }
  }
  fs::remove_all(base);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%d trials, %d kills in %.1f s: %d shots acknowledged, %d interrupted writes found and repaired\n",
              kTrials, kills, seconds, total_acknowledged, interrupted);
  // The kills must have landed mid-save sometimes, or the test proved little.
  EXPECT_GT(interrupted, 0);
  EXPECT_GT(total_acknowledged, kTrials);
}

}  // namespace
}  // namespace viewsphere
