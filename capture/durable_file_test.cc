// The durable-write helper (temp name, fsync, rename, folder fsync) and the
// session lock.
#include "capture/durable_file.h"

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/e2e_util.h"

namespace viewsphere {
namespace {

using viewsphere_test::FilesBelow;
using viewsphere_test::ReadText;
using viewsphere_test::TempDir;
using viewsphere_test::WriteBytes;

TEST(DurableFileTest, TempNamesAreUniqueKeepTheExtensionAndNameTheWriter) {
  const std::string a = UniqueTempPath("/x/dense/fused.ply");
  const std::string b = UniqueTempPath("/x/dense/fused.ply");
  EXPECT_NE(a, b);
  const std::string prefix = "/x/dense/fused.tmp." + std::to_string(::getpid()) + ".";
  ASSERT_EQ(a.rfind(prefix, 0), 0u) << a;
  EXPECT_EQ(a.substr(a.size() - 4), ".ply") << a;
  long pid = 0;
  const std::string name = a.substr(a.rfind('/') + 1);
  EXPECT_TRUE(IsTempNameOf(name, "fused.ply", &pid));
  EXPECT_EQ(pid, ::getpid());
  EXPECT_FALSE(IsTempNameOf(name, "cleaned.ply"));
  EXPECT_FALSE(IsTempNameOf("fused.ply", "fused.ply"));
  EXPECT_FALSE(IsTempNameOf("fused.tmp.12.abc.ply", "fused.ply"));  // not 16 hex digits
  const std::string bare = UniqueTempPath("measure");
  EXPECT_TRUE(IsTempNameOf(bare, "measure")) << bare;
}

TEST(DurableFileTest, FsyncsTheTempFileBeforeTheRenameAndTheFolderAfter) {
  TempDir tmp;
  const std::string path = tmp.Sub("out.json");
  WriteBytes(path, "old");
  std::vector<DurableWriteStep> steps;
  std::string temp_seen;
  const Status status = WriteFileDurably(path, std::string_view("new contents"),
                                         [&](DurableWriteStep step, const std::string& temp) {
                                           steps.push_back(step);
                                           temp_seen = temp;
                                           // Before the rename the old file is still in place.
                                           if (step != DurableWriteStep::kDirFsync) EXPECT_EQ(ReadText(path), "old");
                                           return 0;
                                         });
  ASSERT_TRUE(status.ok()) << status.ToString();
  const std::vector<DurableWriteStep> expected = {DurableWriteStep::kWrite, DurableWriteStep::kFsync,
                                                  DurableWriteStep::kRename, DurableWriteStep::kDirFsync};
  EXPECT_EQ(steps, expected);
  EXPECT_EQ(ReadText(path), "new contents");
  EXPECT_FALSE(std::filesystem::exists(temp_seen));
  EXPECT_EQ(FilesBelow(tmp.Sub("")), std::set<std::string>({"out.json"}));
}

TEST(DurableFileTest, AFailedStepBeforeTheRenameLeavesTheOldFileAndNoTemp) {
  for (DurableWriteStep failing : {DurableWriteStep::kWrite, DurableWriteStep::kFsync, DurableWriteStep::kRename}) {
    SCOPED_TRACE(DurableWriteStepName(failing));
    TempDir tmp;
    const std::string path = tmp.Sub("mesh.ply");
    WriteBytes(path, "old");
    const Status status = WriteFileDurably(path, std::string_view("new"), [&](DurableWriteStep step, const std::string&) {
      return step == failing ? ENOSPC : 0;
    });
    EXPECT_EQ(status.code(), StatusCode::kNoSpace) << status.ToString();
    EXPECT_NE(status.message().find("mesh"), std::string::npos) << status.message();
    EXPECT_EQ(ReadText(path), "old");
    EXPECT_EQ(FilesBelow(tmp.Sub("")), std::set<std::string>({"mesh.ply"}));
  }
  // After the rename the new file stays; a failed folder fsync is still reported.
  TempDir tmp;
  const std::string path = tmp.Sub("mesh.ply");
  WriteBytes(path, "old");
  const Status status = WriteFileDurably(path, std::string_view("new"), [](DurableWriteStep step, const std::string&) {
    return step == DurableWriteStep::kDirFsync ? EIO : 0;
  });
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_EQ(ReadText(path), "new");
}

TEST(DurableFileTest, AWriterThatFailsHalfwayLeavesTheOldFile) {
  TempDir tmp;
  const std::string path = tmp.Sub("cleaned.ply");
  WriteBytes(path, "old cloud");
  const Status status = WriteFileDurably(path, [](const std::string& temp) {
    WriteBytes(temp, "half a clo");
    return Status(StatusCode::kIoError, "the writer gave up");
  });
  EXPECT_EQ(status.code(), StatusCode::kIoError);
  EXPECT_EQ(ReadText(path), "old cloud");
  EXPECT_EQ(FilesBelow(tmp.Sub("")), std::set<std::string>({"cleaned.ply"}));
}

TEST(DurableFileTest, AKilledWriterNeverReplacesTheOldFileAndItsTempIsRemovedLater) {
  TempDir tmp;
  const std::string path = tmp.Sub("fused.ply");
  WriteBytes(path, "old cloud");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // Dies in the middle of writing, as under SIGKILL: no clean-up runs.
    (void)WriteFileDurably(path, [](const std::string& temp) -> Status {
      WriteBytes(temp, "half a cl");
      ::raise(SIGKILL);
      return Status::Ok();
    });
    ::_exit(3);
  }
  int wait_status = 0;
  ASSERT_EQ(::waitpid(child, &wait_status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(wait_status) && WTERMSIG(wait_status) == SIGKILL);
  EXPECT_EQ(ReadText(path), "old cloud");
  std::set<std::string> files = FilesBelow(tmp.Sub(""));
  ASSERT_EQ(files.size(), 2u);
  files.erase("fused.ply");
  long pid = 0;
  ASSERT_TRUE(IsTempNameOf(*files.begin(), "fused.ply", &pid)) << *files.begin();
  EXPECT_EQ(pid, child);
  // The next write removes the dead writer's temp file.
  ASSERT_TRUE(WriteFileDurably(path, std::string_view("new cloud")).ok());
  EXPECT_EQ(ReadText(path), "new cloud");
  EXPECT_EQ(FilesBelow(tmp.Sub("")), std::set<std::string>({"fused.ply"}));
}

TEST(DurableFileTest, ASecondLockOfASessionIsRefusedNamingTheSessionAndTheHolder) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  std::filesystem::create_directory(dir);
  StatusOr<std::unique_ptr<SessionLock>> first = SessionLock::Acquire(dir);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  const std::set<std::string> before = FilesBelow(dir);
  // flock() locks belong to the open file, so a second open in this process is refused as another would be.
  StatusOr<std::unique_ptr<SessionLock>> second = SessionLock::Acquire(dir);
  ASSERT_EQ(second.status().code(), StatusCode::kBusy);
  const std::string& message = second.status().message();
  EXPECT_NE(message.find("session " + dir), std::string::npos) << message;
  EXPECT_NE(message.find("pid " + std::to_string(::getpid()) + ": " + ThisCommandForLock()), std::string::npos)
      << message;
  EXPECT_NE(ThisCommandForLock().find("durable_file_test"), std::string::npos) << ThisCommandForLock();
  EXPECT_EQ(FilesBelow(dir), before);
  first->reset();
  EXPECT_TRUE(SessionLock::Acquire(dir).ok());
}

TEST(DurableFileTest, ALinkPlantedAsTheLockIsRefused) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  std::filesystem::create_directory(dir);
  std::filesystem::create_symlink(tmp.Sub("elsewhere"), dir + "/.lock");
  StatusOr<std::unique_ptr<SessionLock>> lock = SessionLock::Acquire(dir);
  EXPECT_EQ(lock.status().code(), StatusCode::kCorrupt);
  EXPECT_FALSE(std::filesystem::exists(tmp.Sub("elsewhere")));
}

}  // namespace
}  // namespace viewsphere
