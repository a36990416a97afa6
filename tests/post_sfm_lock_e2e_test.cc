// The commands after the SfM (dense, clean, mesh, measure, export) take the
// session's lock: while one of them writes a session, every other is refused
// with a message naming the session and the running command, and touches
// nothing.
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "capture/durable_file.h"
#include "fixtures/synthetic_session.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {

using viewsphere_test::Describe;
using viewsphere_test::FilesBelow;
using viewsphere_test::ReadText;
using viewsphere_test::RunViewsphere;
using viewsphere_test::StartViewsphere;
using viewsphere_test::TempDir;
using viewsphere_test::WithTimeout;

TEST(PostSfmLockE2ETest, ASecondCommandOnTheSessionIsRefusedAndTouchesNothing) {
  TempDir tmp;
  const std::string session = tmp.Sub("session");
  auto made = MakeDefaultSyntheticSession(session, SmallSessionOptions(320, 240, 300.0, 6, 3, 300));
  ASSERT_TRUE(made.ok()) << made.status().ToString();

  viewsphere_test::ChildProcess first = StartViewsphere({"dense", session}, WithTimeout(300));
  ASSERT_GT(first.pid(), 0);
  // Once the lock names it, the first command is held still, so the session
  // does not change while the others try.
  const std::string holder = std::to_string(first.pid()) + "\nviewsphere dense\n";
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (ReadText(session + "/.lock") != holder && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  first.Signal(SIGSTOP);
  ASSERT_EQ(ReadText(session + "/.lock"), holder) << "dense never took the lock:\n" << first.ErrSoFar();
  const std::set<std::string> before = FilesBelow(session);

  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {"dense", session}, {"clean", session}, {"mesh", session}, {"measure", session},
           {"export", session, "--format", "ply"}}) {
    SCOPED_TRACE(args[0]);
    const viewsphere_test::RunResult second = RunViewsphere(args, WithTimeout(60));
    EXPECT_NE(second.exit_code, 0) << Describe(second);
    EXPECT_NE(second.err.find("session " + session + " is being written by another recorder or command (pid " +
                              std::to_string(first.pid()) + ": viewsphere dense)"),
              std::string::npos)
        << Describe(second);
    EXPECT_EQ(FilesBelow(session), before);
    EXPECT_EQ(ReadText(session + "/.lock"), holder);
  }

  first.Signal(SIGCONT);
  const viewsphere_test::RunResult finished = first.Wait();
  EXPECT_EQ(finished.exit_code, 0) << Describe(finished);
  EXPECT_TRUE(std::filesystem::is_regular_file(session + "/dense/fused.ply"));
  // The lock went with the process.
  EXPECT_TRUE(SessionLock::Acquire(session).ok());
}

}  // namespace
}  // namespace viewsphere
