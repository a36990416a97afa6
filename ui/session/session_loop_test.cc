// SessionLoop::RemoveShot on a rendered synthetic session through the real
// SfM engine: the model is rebuilt without the shot, the removal is on disk
// (the file kept), a resume leaves the shot out, and bad requests say why.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/session_store.h"
#include "fixtures/synthetic_session.h"
#include "tests/e2e_util.h"
#include "ui/session/session_loop.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;

// 15° apart: without one of them the gap is 30°, which the engine bridges. (At 480x360 a 45° or 60°
// gap is not: the shots after it fail in the rebuilt model, exactly as in a resume.)
constexpr int kShots = 24;

// A session of kShots views on one ring, made once; each test works on a copy.
class SessionLoopRemoveTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    made_ = new viewsphere_test::TempDir();
    StatusOr<SyntheticSession> made = MakeDefaultSyntheticSession(
        made_->Sub("session"), SmallSessionOptions(480, 360, 420.0, kShots, 0, 500));
    ASSERT_TRUE(made.ok()) << made.status().ToString();
  }
  static void TearDownTestSuite() {
    delete made_;
    made_ = nullptr;
  }

  void SetUp() override {
    ASSERT_NE(made_, nullptr);
    dir_ = temp_.Sub("session");
    fs::copy(made_->Sub("session"), dir_, fs::copy_options::recursive);
    fs::remove_all(fs::path(dir_) / "model");  // the ground truth's, not the loop's
  }

  // The loop as `resume` runs it over a recorded session.
  static SessionLoopOptions ResumeOptions() {
    SessionLoopOptions options;
    options.quiet = true;
    options.loop.hints_followed = false;
    options.loop.retry_failed_after_registration = true;
    options.loop.guidance.examination.reject_off_hint = false;  // as replay and resume without --strict
    return options;
  }

  static std::vector<std::string> Registered(const CaptureLoop& loop) {
    std::vector<std::string> names = loop.sfm().RegisteredImages();
    std::sort(names.begin(), names.end());
    return names;
  }

  std::unique_ptr<SessionStore> OpenStore() const {
    StatusOr<std::unique_ptr<SessionStore>> store = SessionStore::Open(dir_, SessionStoreOptions());
    EXPECT_TRUE(store.ok()) << store.status().ToString();
    return store.ok() ? std::move(*store) : nullptr;
  }

  static bool InModel(const CaptureLoop& loop, const std::string& name) {
    for (const auto& [id, image] : loop.sfm().model().images)
      if (image.name == name) return true;
    return false;
  }

  static inline viewsphere_test::TempDir* made_ = nullptr;
  viewsphere_test::TempDir temp_;
  std::string dir_;
};

TEST_F(SessionLoopRemoveTest, RemovingAShotRebuildsTheModelWithoutItAndResumeLeavesItOut) {
  std::unique_ptr<SessionStore> store = OpenStore();
  ASSERT_NE(store, nullptr);
  SessionLoop session(dir_, ResumeOptions());
  const auto start = std::chrono::steady_clock::now();
  ASSERT_TRUE(session.Start(store->header()).ok());
  ASSERT_TRUE(session.CatchUp(store.get()).ok());
  const double catch_up_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(session.loop()->NumRegistered(), kShots) << "every view of the ring registers before the removal";
  ASSERT_TRUE(InModel(*session.loop(), "0005.jpg"));

  StatusOr<ShotRemoval> removal = session.RemoveShot(store.get(), 5);
  ASSERT_TRUE(removal.ok()) << removal.status().ToString();
  EXPECT_EQ(removal->shot_id, 5);
  EXPECT_EQ(removal->shots_reprocessed, kShots - 1);
  EXPECT_EQ(removal->num_registered, kShots - 1);
  EXPECT_EQ(removal->message, "shot 5 removed; model has " + std::to_string(kShots - 1) + " images");
  // What a removal costs, beside what the same shots cost the first time (docs/gui.md quotes these).
  std::printf("%d shots 480x360: first pass %.1f s; removing shot 5 (rebuild over %d) %.1f s\n", kShots, catch_up_s,
              removal->shots_reprocessed, removal->seconds);
  EXPECT_EQ(session.loop()->NumRegistered(), kShots - 1);
  EXPECT_EQ(session.loop()->NumShots(), kShots - 1);
  EXPECT_FALSE(InModel(*session.loop(), "0005.jpg"));
  EXPECT_EQ(store->shots()[4].status, ShotStatus::kRemoved);
  EXPECT_EQ(store->shots()[4].reason, kRemovedByPersonReason);
  const std::vector<std::string> rebuilt = Registered(*session.loop());
  // Every other shot registered again in the rebuilt model.
  for (const ShotRecord& shot : store->shots()) {
    if (shot.id == 5) continue;
    EXPECT_EQ(shot.status, ShotStatus::kRegistered) << shot.file << ": " << shot.reason;
  }
  ASSERT_TRUE(store->Close().ok());

  // On disk: the removal is journaled, the file kept and still verified.
  const SessionSnapshot snapshot = VerifySession(dir_);
  ASSERT_TRUE(snapshot.status().ok()) << snapshot.status().ToString();
  ASSERT_EQ(snapshot.shots.size(), static_cast<size_t>(kShots));
  EXPECT_EQ(snapshot.shots[4].status, ShotStatus::kRemoved);
  EXPECT_EQ(snapshot.shots[4].reason, kRemovedByPersonReason);
  EXPECT_TRUE(fs::is_regular_file(fs::path(dir_) / ShotFileName(5)));

  // A resume (a new loop over the reopened session) leaves it out and keeps its status.
  store = OpenStore();
  ASSERT_NE(store, nullptr);
  SessionLoop resumed(dir_, ResumeOptions());
  ASSERT_TRUE(resumed.Start(store->header()).ok());
  ASSERT_TRUE(resumed.CatchUp(store.get()).ok());
  EXPECT_EQ(resumed.loop()->NumShots(), kShots - 1);
  EXPECT_EQ(resumed.loop()->NumRegistered(), kShots - 1);
  EXPECT_FALSE(InModel(*resumed.loop(), "0005.jpg"));
  EXPECT_EQ(Registered(*resumed.loop()), rebuilt) << "the rebuild is the model a resume makes";
  EXPECT_EQ(store->shots()[4].status, ShotStatus::kRemoved);
  ASSERT_TRUE(store->Close().ok());
}

TEST_F(SessionLoopRemoveTest, TheFirstShotOfTheModelAndUndoAndBadRequests) {
  std::unique_ptr<SessionStore> store = OpenStore();
  ASSERT_NE(store, nullptr);
  SessionLoop session(dir_, ResumeOptions());
  ASSERT_TRUE(session.Start(store->header()).ok());
  ASSERT_TRUE(session.CatchUp(store.get()).ok());
  ASSERT_EQ(session.loop()->NumRegistered(), kShots);

  // Shot 1 started the model: the rest start another one.
  StatusOr<ShotRemoval> first = session.RemoveShot(store.get(), 1);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_EQ(session.loop()->NumRegistered(), kShots - 1);
  EXPECT_FALSE(InModel(*session.loop(), "0001.jpg"));

  // Undo takes the newest shot not removed yet.
  StatusOr<ShotRemoval> undo = session.RemoveShot(store.get(), kUndoLastShot);
  ASSERT_TRUE(undo.ok()) << undo.status().ToString();
  EXPECT_EQ(undo->shot_id, kShots);
  EXPECT_EQ(session.loop()->NumRegistered(), kShots - 2);
  EXPECT_FALSE(InModel(*session.loop(), ShotFileName(kShots).substr(6)));

  // Requests that change nothing: a shot that does not exist, one removed already.
  const uint64_t journal_bytes = fs::file_size(fs::path(dir_) / "journal.jsonl");
  StatusOr<ShotRemoval> unknown = session.RemoveShot(store.get(), 99);
  EXPECT_EQ(unknown.status().code(), StatusCode::kNotFound);
  EXPECT_NE(unknown.status().message().find("there is no shot 99"), std::string::npos) << unknown.status().ToString();
  StatusOr<ShotRemoval> again = session.RemoveShot(store.get(), 1);
  EXPECT_EQ(again.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(again.status().message(), "shot 1 is removed already");
  EXPECT_EQ(fs::file_size(fs::path(dir_) / "journal.jsonl"), journal_bytes);
  EXPECT_EQ(session.loop()->NumRegistered(), kShots - 2);
  ASSERT_TRUE(store->Close().ok());
}

TEST_F(SessionLoopRemoveTest, RemovingTheOnlyShotLeavesNoModelAndNothingToUndo) {
  // A session of one shot: the first view of the ring.
  std::unique_ptr<SessionStore> full = OpenStore();
  ASSERT_NE(full, nullptr);
  const SessionHeader header = full->header();
  ASSERT_TRUE(full->Close().ok());
  const std::string one = temp_.Sub("one");
  StatusOr<std::unique_ptr<SessionStore>> store = SessionStore::Create(one, header, SessionStoreOptions());
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  ShotInput input;
  input.image = cv::imread((fs::path(dir_) / ShotFileName(1)).string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(input.image.empty());
  ASSERT_TRUE((*store)->AddShot(input).ok());

  SessionLoop session(one, ResumeOptions());
  ASSERT_TRUE(session.Start((*store)->header()).ok());
  ASSERT_TRUE(session.CatchUp(store->get()).ok());
  StatusOr<ShotRemoval> removal = session.RemoveShot(store->get(), kUndoLastShot);
  ASSERT_TRUE(removal.ok()) << removal.status().ToString();
  EXPECT_EQ(removal->shot_id, 1);
  EXPECT_EQ(removal->shots_reprocessed, 0);
  EXPECT_EQ(removal->message, "shot 1 removed; no model (fewer than two shots registered)");
  EXPECT_EQ(session.loop()->NumShots(), 0);
  StatusOr<ShotRemoval> nothing = session.RemoveShot(store->get(), kUndoLastShot);
  EXPECT_EQ(nothing.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(nothing.status().message(), "every shot is removed already");
  ASSERT_TRUE((*store)->Close().ok());
}

}  // namespace
}  // namespace viewsphere
