#include "recon/sfm/colmap_runner.h"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

// Puts fake `colmap` scripts first on PATH (the runner itself never uses a
// shell; the fakes are scripts for brevity) and restores the environment.
class FakeColmapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/vs_fake_colmap_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    std::filesystem::create_directory(dir_ + "/bin");
    const char* path = std::getenv("PATH");
    old_path_ = path ? path : "";
    const char* env = std::getenv("VIEWSPHERE_COLMAP");
    if (env) old_env_ = env;
    unsetenv("VIEWSPHERE_COLMAP");
    setenv("PATH", (dir_ + "/bin:" + old_path_).c_str(), 1);
    ClearColmapCancel();
  }
  void TearDown() override {
    ClearColmapCancel();
    setenv("PATH", old_path_.c_str(), 1);
    if (old_env_)
      setenv("VIEWSPHERE_COLMAP", old_env_->c_str(), 1);
    else
      unsetenv("VIEWSPHERE_COLMAP");
    std::filesystem::remove_all(dir_);
  }
  void WriteScript(const std::string& path, const std::string& body) {
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    ::chmod(path.c_str(), 0755);
  }
  void WriteFakeColmap(const std::string& body) { WriteScript(dir_ + "/bin/colmap", body); }
  ColmapRunnerOptions Options() {
    ColmapRunnerOptions options;
    options.log_dir = dir_ + "/logs";
    return options;
  }

  std::string dir_;
  std::string old_path_;
  std::optional<std::string> old_env_;
};

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST_F(FakeColmapTest, NonZeroExitIsInternalWithCommandAndLogTail) {
  WriteFakeColmap(
      "i=1; while [ $i -le 30 ]; do echo \"progress line $i\"; i=$((i+1)); done\n"
      "echo 'F1212 database.cc:123] Check failed: bad database' >&2\nexit 3");
  ColmapRunnerOptions options = Options();
  int lines = 0;
  options.on_line = [&](const std::string&) { ++lines; };
  ColmapRunner runner(options);
  StatusOr<ColmapRunResult> result = runner.Run({"feature_extractor", "--database_path", "/x/db.db"});
  ASSERT_FALSE(result.ok());
  const Status& status = result.status();
  EXPECT_EQ(status.code(), StatusCode::kInternal);
  EXPECT_NE(status.message().find("colmap feature_extractor failed with exit code 3"), std::string::npos)
      << status.message();
  EXPECT_NE(status.message().find("--database_path /x/db.db"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("Check failed: bad database"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("progress line 30"), std::string::npos);
  EXPECT_EQ(status.message().find("progress line 3\n"), std::string::npos);  // only the last lines
  EXPECT_EQ(lines, 31);
  // The whole output is in the call's log file.
  std::vector<std::filesystem::path> logs;
  for (const auto& entry : std::filesystem::directory_iterator(dir_ + "/logs")) logs.push_back(entry.path());
  ASSERT_EQ(logs.size(), 1u);
  EXPECT_NE(status.message().find(logs[0].string()), std::string::npos);
  const std::string log = ReadFile(logs[0]);
  EXPECT_NE(log.find("progress line 1\n"), std::string::npos);
  EXPECT_NE(log.find("bad database"), std::string::npos);
  EXPECT_NE(log.find("exit code 3"), std::string::npos);
}

TEST_F(FakeColmapTest, TimeoutStopsTheProcessGroupQuickly) {
  WriteFakeColmap("sleep 30 &\necho $! > " + dir_ + "/child.pid\necho started\nwait");
  ColmapRunnerOptions options = Options();
  options.timeout = std::chrono::seconds(1);
  ColmapRunner runner(options);
  const auto start = std::chrono::steady_clock::now();
  StatusOr<ColmapRunResult> result = runner.Run({"mapper", "--database_path", "db.db"});
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kTimeout);
  EXPECT_NE(result.status().message().find("colmap mapper did not finish within 1.0 s"), std::string::npos)
      << result.status().message();
  EXPECT_GE(elapsed, 1.0);
  EXPECT_LT(elapsed, 3.0);
  // What it started went with it.
  const pid_t child = std::stoi(ReadFile(dir_ + "/child.pid"));
  // Gone, or a zombie waiting for whoever adopted it to reap it.
  auto gone_or_zombie = [child] {
    std::ifstream stat("/proc/" + std::to_string(child) + "/stat");
    std::string pid, comm, state;
    if (!(stat >> pid >> comm >> state)) return true;
    return state == "Z";
  };
  bool gone = false;
  for (int i = 0; i < 50 && !gone; ++i) {
    gone = gone_or_zombie();
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(gone) << "sleep " << child << " survived";
}

TEST_F(FakeColmapTest, IgnoredSigtermIsFollowedBySigkill) {
  WriteFakeColmap("trap '' TERM\necho ignoring\nwhile true; do sleep 0.1; done");
  ColmapRunnerOptions options = Options();
  options.timeout = std::chrono::milliseconds(500);
  options.kill_grace = std::chrono::milliseconds(500);
  ColmapRunner runner(options);
  const auto start = std::chrono::steady_clock::now();
  StatusOr<ColmapRunResult> result = runner.Run({"bundle_adjuster"});
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(result.status().code(), StatusCode::kTimeout);
  EXPECT_LT(elapsed, 3.0);
}

TEST_F(FakeColmapTest, CrashIsNamedBySignal) {
  WriteFakeColmap("echo 'about to crash'\nkill -SEGV $$");
  ColmapRunner runner(Options());
  StatusOr<ColmapRunResult> result = runner.Run({"poisson_mesher"});
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kInternal);
  EXPECT_NE(result.status().message().find("colmap poisson_mesher was killed by signal 11 (Segmentation fault)"),
            std::string::npos)
      << result.status().message();
  EXPECT_NE(result.status().message().find("about to crash"), std::string::npos);
}

TEST_F(FakeColmapTest, MissingBinaryIsUnavailable) {
  setenv("PATH", (dir_ + "/bin").c_str(), 1);  // holds no colmap
  ColmapRunner runner(Options());
  StatusOr<ColmapRunResult> result = runner.Run({"feature_extractor"});
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kUnavailable);
  EXPECT_EQ(result.status().message(),
            "colmap not found on PATH: install Debian's colmap package (scripts/setup.sh) or set VIEWSPHERE_COLMAP");
  setenv("VIEWSPHERE_COLMAP", (dir_ + "/no/such/colmap").c_str(), 1);
  result = runner.Run({"feature_extractor"});
  EXPECT_EQ(result.status().code(), StatusCode::kUnavailable);
  EXPECT_NE(result.status().message().find("VIEWSPHERE_COLMAP=" + dir_ + "/no/such/colmap"), std::string::npos);
  // A file that is there but not executable.
  std::ofstream(dir_ + "/bin/colmap") << "not a program";
  unsetenv("VIEWSPHERE_COLMAP");
  EXPECT_EQ(runner.Run({"mapper"}).status().code(), StatusCode::kUnavailable);
}

TEST_F(FakeColmapTest, ArgumentsReachColmapVerbatimAndWallTimeIsMeasured) {
  // VIEWSPHERE_COLMAP wins over PATH; no shell ever sees the arguments.
  WriteFakeColmap("echo wrong binary; exit 1");
  const std::string echo = dir_ + "/echo_args";
  WriteScript(echo, "sleep 0.3\nfor a in \"$@\"; do echo \"[$a]\"; done");
  setenv("VIEWSPHERE_COLMAP", echo.c_str(), 1);
  ColmapRunner runner(Options());
  StatusOr<std::string> binary = runner.ResolveBinary();
  ASSERT_TRUE(binary.ok());
  EXPECT_EQ(*binary, echo);
  StatusOr<ColmapRunResult> result = runner.Run({"model_analyzer", "a b;echo pwned", "$HOME", "'quoted'", ""});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->exit_code, 0);
  EXPECT_EQ(result->tail, (std::vector<std::string>{"[model_analyzer]", "[a b;echo pwned]", "[$HOME]", "['quoted']",
                                                    "[]"}));
  EXPECT_EQ(result->argv.front(), echo);
  EXPECT_EQ(result->argv.size(), 6u);
  EXPECT_GE(result->wall_s, 0.3);
  EXPECT_LT(result->wall_s, 5.0);
  EXPECT_TRUE(std::filesystem::exists(result->log_path));
  // An explicit binary wins over both.
  ColmapRunnerOptions explicit_binary = Options();
  explicit_binary.binary = dir_ + "/bin/colmap";
  EXPECT_EQ(ColmapRunner(explicit_binary).Run({"mapper"}).status().code(), StatusCode::kInternal);
}

TEST_F(FakeColmapTest, TailKeepsTheLastLinesOnly) {
  WriteFakeColmap("i=1; while [ $i -le 100 ]; do echo \"line $i\"; i=$((i+1)); done");
  ColmapRunnerOptions options = Options();
  options.tail_lines = 3;
  options.log_dir.clear();
  StatusOr<ColmapRunResult> result = ColmapRunner(options).Run({"mapper"});
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->tail, (std::vector<std::string>{"line 98", "line 99", "line 100"}));
  EXPECT_TRUE(result->log_path.empty());
}

// A chatty colmap (progress lines, one endless line) costs bounded memory and
// log space, and the result says what it did not keep.
TEST_F(FakeColmapTest, OutputKeepsHeadAndTailWithinCapsAndCountsTheRest) {
  // 1000 lines, then 100000 bytes without a newline (head -c of an endless stream), then a last line.
  WriteFakeColmap("i=1; while [ $i -le 1000 ]; do echo \"line $i\"; i=$((i+1)); done\n"
                  "head -c 100000 /dev/zero | tr '\\0' x; echo\necho last; exit 3");
  ColmapRunnerOptions options = Options();
  options.head_lines = 2;
  options.tail_lines = 3;
  options.max_line_bytes = 100;
  options.max_log_bytes = 4096;
  StatusOr<ColmapRunResult> result = ColmapRunner(options).Run({"mapper"});
  ASSERT_EQ(result.status().code(), StatusCode::kInternal);
  const std::string& message = result.status().message();
  // 1002 lines: head 2, tail 3 (line 1000, the cut line, "last"), 997 in neither.
  EXPECT_NE(message.find("997 output lines and 99900 bytes of over-long lines not kept in memory"),
            std::string::npos) << message;
  EXPECT_NE(message.find("the log stopped after its cap"), std::string::npos) << message;
  EXPECT_NE(message.find("| " + std::string(100, 'x') + " [99900 more bytes cut]"), std::string::npos) << message;
  EXPECT_NE(message.find("| last"), std::string::npos) << message;

  WriteFakeColmap("i=1; while [ $i -le 1000 ]; do echo \"line $i\"; i=$((i+1)); done\n"
                  "head -c 100000 /dev/zero | tr '\\0' x; echo\necho last");
  result = ColmapRunner(options).Run({"mapper"});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->head, (std::vector<std::string>{"line 1", "line 2"}));
  ASSERT_EQ(result->tail.size(), 3u);
  EXPECT_EQ(result->tail[0], "line 1000");
  EXPECT_EQ(result->tail[1], std::string(100, 'x') + " [99900 more bytes cut]");
  EXPECT_EQ(result->tail[2], "last");
  EXPECT_EQ(result->lines_dropped, 997u);
  EXPECT_EQ(result->bytes_dropped, 99900u);
  // Output: 1000 lines of 7-10 bytes (8893), 100001, 5: 108899 bytes; 4096 of them are logged.
  EXPECT_EQ(result->log_bytes_dropped, 108899u - 4096u);
  const std::string log = ReadFile(result->log_path);
  EXPECT_LT(log.size(), 4096u + 1024u);
  EXPECT_NE(log.find("# log capped at 4096 bytes: 104803 more bytes of output were not logged"), std::string::npos)
      << log.substr(log.size() > 400 ? log.size() - 400 : 0);
  // A short output is in both the head and the tail.
  WriteFakeColmap("echo one; echo two");
  result = ColmapRunner(options).Run({"mapper"});
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->head, (std::vector<std::string>{"one", "two"}));
  EXPECT_EQ(result->tail, (std::vector<std::string>{"one", "two"}));
  EXPECT_EQ(result->lines_dropped, 0u);

  options.max_line_bytes = 10;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
}

// Reads the pid a fake colmap wrote to `path` (waits up to 5 s for it).
pid_t WaitForPidFile(const std::string& path) {
  for (int i = 0; i < 500; ++i) {
    std::ifstream in(path);
    pid_t pid = 0;
    if (in >> pid && pid > 0) return pid;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

// Gone, or a zombie waiting for whoever adopted it to reap it.
bool GoneOrZombie(pid_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string id, comm, state;
  if (!(stat >> id >> comm >> state)) return true;
  return state == "Z";
}

// The test's own handler, to see that the runner passes stop signals on.
std::atomic<int> g_test_handler_signal{0};
extern "C" void TestStopHandler(int sig) { g_test_handler_signal = sig; }

// A stop requested while colmap runs (the cancel call, SIGINT, SIGTERM) ends
// the call within a moment: colmap's process group is stopped and the call
// returns kCancelled; the caller's own handler still sees the signal.
TEST_F(FakeColmapTest, CancelAndStopSignalsEndTheCallPromptly) {
  const std::string pid_file = dir_ + "/colmap.pid";
  WriteFakeColmap("echo $$ > " + pid_file + "\necho mapping\nexec sleep 30");
  for (const int how : {0, SIGINT, SIGTERM}) {
    std::filesystem::remove(pid_file);
    g_test_handler_signal = 0;
    struct sigaction mine {}, saved {};
    mine.sa_handler = TestStopHandler;
    sigemptyset(&mine.sa_mask);
    if (how != 0) ASSERT_EQ(::sigaction(how, &mine, &saved), 0);
    ColmapRunnerOptions options = Options();
    options.timeout = std::chrono::seconds(5);  // far beyond the 2 s allowed
    ColmapRunner runner(options);
    std::thread stopper([&] {
      WaitForPidFile(pid_file);
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      if (how == 0) CancelColmapRuns();
      else ::kill(::getpid(), how);
    });
    const auto start = std::chrono::steady_clock::now();
    StatusOr<ColmapRunResult> result = runner.Run({"mapper", "--database_path", "db.db"});
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    stopper.join();
    ASSERT_FALSE(result.ok()) << how;
    EXPECT_EQ(result.status().code(), StatusCode::kCancelled) << result.status().ToString();
    EXPECT_NE(result.status().message().find("colmap mapper was stopped"), std::string::npos)
        << result.status().message();
    if (how != 0) EXPECT_NE(result.status().message().find(::strsignal(how)), std::string::npos)
        << result.status().message();
    EXPECT_LT(elapsed, 2.0) << "signal " << how;
    const pid_t child = WaitForPidFile(pid_file);
    ASSERT_GT(child, 0);
    bool gone = false;
    for (int i = 0; i < 100 && !gone; ++i) {
      gone = GoneOrZombie(child);
      if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_TRUE(gone) << "colmap " << child << " survived the stop";
    if (!gone) ::kill(child, SIGKILL);
    if (how != 0) {
      EXPECT_EQ(g_test_handler_signal.load(), how) << "the caller's handler did not see the signal";
      // The caller's handler is back in place.
      struct sigaction now {};
      ASSERT_EQ(::sigaction(how, nullptr, &now), 0);
      EXPECT_EQ(now.sa_handler, &TestStopHandler);
      ::sigaction(how, &saved, nullptr);
    }
    // Until cleared, later calls are cancelled at once (the user asked to stop).
    const auto again = std::chrono::steady_clock::now();
    EXPECT_EQ(runner.Run({"mapper"}).status().code(), StatusCode::kCancelled);
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - again).count(), 0.5);
    ClearColmapCancel();
  }
  // A colmap that ignores SIGTERM gets SIGKILL after the grace.
  WriteFakeColmap("trap '' TERM INT\necho $$ > " + pid_file + "\nwhile true; do sleep 0.1; done");
  std::filesystem::remove(pid_file);
  ColmapRunnerOptions options = Options();
  options.timeout = std::chrono::seconds(5);
  options.kill_grace = std::chrono::milliseconds(300);
  std::thread stopper([&] {
    WaitForPidFile(pid_file);
    CancelColmapRuns();
  });
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(ColmapRunner(options).Run({"mapper"}).status().code(), StatusCode::kCancelled);
  stopper.join();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 2.0);
}

// colmap dies with the process that started it, even when that one is
// SIGKILLed (no handler runs): the child has PR_SET_PDEATHSIG.
// The GUI's Cancel stops its own call only: a cancel_requested that turns
// true ends that call (kCancelled, the process gone) and the next call runs.
TEST_F(FakeColmapTest, ACallsOwnCancelStopsThatCallOnly) {
  const std::string pid_file = dir_ + "/colmap.pid";
  WriteFakeColmap("echo $$ > " + pid_file + "\necho mapping\nexec sleep 30");
  std::atomic<bool> cancel{false};
  ColmapRunnerOptions options = Options();
  options.timeout = std::chrono::seconds(10);
  options.cancel_requested = [&cancel] { return cancel.load(); };
  ColmapRunner runner(options);
  std::thread stopper([&] {
    WaitForPidFile(pid_file);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    cancel = true;
  });
  const auto start = std::chrono::steady_clock::now();
  StatusOr<ColmapRunResult> result = runner.Run({"mapper", "--database_path", "db.db"});
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  stopper.join();
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kCancelled) << result.status().ToString();
  EXPECT_NE(result.status().message().find("the run was cancelled"), std::string::npos) << result.status().message();
  EXPECT_LT(elapsed, 4.0);
  const pid_t child = WaitForPidFile(pid_file);
  bool gone = false;
  for (int i = 0; i < 100 && !gone; ++i) {
    gone = GoneOrZombie(child);
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(gone) << "colmap " << child << " survived the cancel";
  if (!gone) ::kill(child, SIGKILL);

  WriteFakeColmap("echo done");
  cancel = false;
  StatusOr<ColmapRunResult> next = runner.Run({"mapper"});
  EXPECT_TRUE(next.ok()) << next.status().ToString();
}

TEST_F(FakeColmapTest, ColmapDiesWithAKilledParent) {
  const std::string pid_file = dir_ + "/colmap.pid";
  WriteFakeColmap("echo $$ > " + pid_file + "\nexec sleep 30");
  // Adopt orphans, so the fake colmap becomes our child when its parent dies
  // and its end can be waited for exactly.
  ASSERT_EQ(::prctl(PR_SET_CHILD_SUBREAPER, 1), 0);
  const pid_t parent = ::fork();
  ASSERT_GE(parent, 0);
  if (parent == 0) {
    ColmapRunnerOptions options = Options();
    options.timeout = std::chrono::seconds(60);
    (void)ColmapRunner(options).Run({"patch_match_stereo"});
    ::_exit(0);
  }
  const pid_t colmap = WaitForPidFile(pid_file);
  ASSERT_GT(colmap, 0);
  ASSERT_EQ(::kill(parent, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(parent, &status, 0), parent);
  const auto killed_at = std::chrono::steady_clock::now();
  bool gone = false;
  while (!gone && std::chrono::steady_clock::now() - killed_at < std::chrono::seconds(3)) {
    const pid_t reaped = ::waitpid(colmap, &status, WNOHANG);
    gone = reaped == colmap || (reaped < 0 && errno == ECHILD && GoneOrZombie(colmap));
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(gone) << "colmap " << colmap << " outlived its killed parent " << parent;
  if (!gone) {
    ::kill(colmap, SIGKILL);
    ::waitpid(colmap, &status, 0);
  } else if (WIFSIGNALED(status)) {
    EXPECT_EQ(WTERMSIG(status), SIGKILL);
  }
  ::prctl(PR_SET_CHILD_SUBREAPER, 0);
}

TEST(ColmapCommandsTest, BuildersPassCpuFlagsAndKnownIntrinsics) {
  FeatureExtractionOptions extraction;
  extraction.database_path = "/s/db.db";
  extraction.image_path = "/s/images";
  CameraIntrinsics camera;
  camera.model = "PINHOLE";
  camera.width = 640;
  camera.height = 480;
  camera.params = {520.123, 520.123, 320, 240};
  extraction.camera = camera;
  extraction.existing_camera_id = 2;
  const std::vector<std::string> args = FeatureExtractorArgs(extraction);
  EXPECT_EQ(args[0], "feature_extractor");
  auto value_of = [&](const std::vector<std::string>& a, const std::string& flag) -> std::string {
    auto it = std::find(a.begin(), a.end(), flag);
    return it == a.end() || it + 1 == a.end() ? "<missing>" : *(it + 1);
  };
  EXPECT_EQ(value_of(args, "--database_path"), "/s/db.db");
  EXPECT_EQ(value_of(args, "--image_path"), "/s/images");
  EXPECT_EQ(value_of(args, "--SiftExtraction.use_gpu"), "0");
  EXPECT_EQ(value_of(args, "--ImageReader.single_camera"), "1");
  EXPECT_EQ(value_of(args, "--ImageReader.camera_model"), "PINHOLE");
  EXPECT_EQ(value_of(args, "--ImageReader.camera_params"), "520.123,520.123,320,240");
  EXPECT_EQ(value_of(args, "--ImageReader.existing_camera_id"), "2");
  EXPECT_EQ(value_of(args, "--image_list_path"), "<missing>");

  ExhaustiveMatchingOptions matching;
  matching.database_path = "/s/db.db";
  const std::vector<std::string> match_args = ExhaustiveMatcherArgs(matching);
  EXPECT_EQ(match_args[0], "exhaustive_matcher");
  EXPECT_EQ(value_of(match_args, "--database_path"), "/s/db.db");
  EXPECT_EQ(value_of(match_args, "--SiftMatching.use_gpu"), "0");

  PairMatchingOptions pairs;
  pairs.database_path = "/s/db.db";
  pairs.pairs_path = "/s/pairs.txt";
  const std::vector<std::string> pair_args = MatchesImporterArgs(pairs);
  EXPECT_EQ(value_of(pair_args, "--match_list_path"), "/s/pairs.txt");
  EXPECT_EQ(value_of(pair_args, "--match_type"), "pairs");
  EXPECT_EQ(value_of(pair_args, "--SiftMatching.use_gpu"), "0");

  FeatureExtractionOptions bad = extraction;
  bad.camera->params.pop_back();
  EXPECT_FALSE(bad.Check().ok());
  EXPECT_EQ(CommandLineText({"colmap", "a b", "c"}), "colmap 'a b' c");
}

}  // namespace
}  // namespace viewsphere
