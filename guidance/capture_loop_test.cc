#include "guidance/capture_loop.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "guidance/shot_worker.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

// A ring of renders of the textured object (640x480, f = 560), 20° apart.
class CaptureLoopTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(::testing::TempDir() + "/capture_loop_test_" + std::to_string(::getpid()));
    fs::create_directories(*dir_ + "/images");
    const SyntheticWorld world{SyntheticSceneOptions()};
    auto renderer = Renderer::Create();
    ASSERT_TRUE(renderer.ok()) << renderer.status().ToString();
    intrinsics_ = new CameraIntrinsics();
    intrinsics_->model = "PINHOLE";
    intrinsics_->width = 640;
    intrinsics_->height = 480;
    intrinsics_->params = {560, 560, 320, 240};
    intrinsics_->source = "synthetic";
    const Eigen::AlignedBox3d bounds = world.ObjectBounds();
    const double distance = 2.6 * 0.5 * bounds.diagonal().norm();
    RenderOptions render;
    render.msaa_samples = 1;
    for (int i = 0; i < 8; ++i) {
      const double az = i * 20.0 * M_PI / 180.0, el = 20.0 * M_PI / 180.0;
      const Eigen::Vector3d eye = bounds.center() + distance * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                                               std::cos(el) * std::sin(az), std::sin(el));
      auto result = (*renderer)->Render(world, *intrinsics_, LookAt(eye, bounds.center(), Eigen::Vector3d::UnitZ()), render);
      ASSERT_TRUE(result.ok());
      ASSERT_TRUE(cv::imwrite(Image(i), result->image));
    }
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete intrinsics_;
  }
  static std::string Image(int i) { return *dir_ + "/images/view_" + std::to_string(i) + ".png"; }
  static CaptureLoopOptions Options(const std::string& workspace) {
    CaptureLoopOptions options;
    options.sfm.workspace_dir = *dir_ + "/" + workspace;
    options.sfm.known_intrinsics = *intrinsics_;
    options.final_colmap_adjust = false;
    return options;
  }
  static std::string* dir_;
  static CameraIntrinsics* intrinsics_;
};
std::string* CaptureLoopTest::dir_ = nullptr;
CameraIntrinsics* CaptureLoopTest::intrinsics_ = nullptr;

TEST_F(CaptureLoopTest, ReplayRegistersTheRingWithinThePartnerCaps) {
  CaptureLoopOptions options = Options("replay");
  options.hints_followed = false;
  options.max_unknown_pose_partners = 2;
  options.max_rematch_partners = 1;
  CaptureLoop loop(options);
  ASSERT_TRUE(loop.Begin().ok());
  EXPECT_EQ(loop.hint().kind, HintKind::kStart);
  for (int i = 0; i < 8; ++i) {
    auto outcome = loop.ProcessShot(Image(i));
    ASSERT_TRUE(outcome.ok()) << outcome.status().ToString();
    EXPECT_EQ(outcome->shot, i + 1);
    EXPECT_LE(outcome->partners.size(), 2u);
    // Both rounds together: never more than the two caps.
    EXPECT_LE(outcome->stats.partners.size(), 3u) << outcome->name;
    EXPECT_EQ(outcome->state, i == 0 ? ShotState::kWaiting : ShotState::kRegistered) << outcome->reason;
    EXPECT_GT(outcome->latency_ms, 0.0);
  }
  EXPECT_EQ(loop.NumRegistered(), 8);
  EXPECT_EQ(loop.StateOf("view_0.png"), ShotState::kRegistered);
  // The object volume holds the points near the centre and is oriented z-up.
  auto volume = loop.Volume();
  ASSERT_TRUE(volume.ok()) << volume.status().ToString();
  EXPECT_TRUE(volume->Contains(volume->center));
  ASSERT_TRUE(loop.Finish(*dir_ + "/replay_model").ok());
  EXPECT_TRUE(fs::exists(*dir_ + "/replay_model/images.bin"));
  EXPECT_TRUE(ReadObjectVolume(*dir_ + "/replay_model/object.json").ok());
}

TEST_F(CaptureLoopTest, WorkerProcessesShotsInOrderBesideTheCaller) {
  CaptureLoop loop(Options("worker"));
  ASSERT_TRUE(loop.Begin().ok());
  int after_shot_calls = 0;
  std::vector<ShotWorker::Completion> done;
  {
    ShotWorker worker(&loop, [&after_shot_calls](const CaptureLoop&, const ShotWorker::Completion&) { ++after_shot_calls; });
    for (int i = 0; i < 4; ++i) worker.Submit(100 + i, Image(i), "");
    worker.Submit(200, *dir_ + "/images/missing.png", "");
    worker.Drain();
    EXPECT_EQ(worker.Pending(), 0);
    done = worker.Poll();
    EXPECT_TRUE(worker.Poll().empty());
  }
  ASSERT_EQ(done.size(), 5u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(done[i].shot_id, 100 + i);
    ASSERT_TRUE(done[i].outcome.ok()) << done[i].outcome.status().ToString();
  }
  EXPECT_EQ(done[1].outcome->state, ShotState::kRegistered);
  EXPECT_EQ(done[4].outcome.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(after_shot_calls, 5);
}

TEST_F(CaptureLoopTest, AFullWorkerQueueMakesSubmitWaitAndLosesNoShot) {
  CaptureLoop loop(Options("full_queue"));
  ASSERT_TRUE(loop.Begin().ok());
  std::mutex mutex;
  std::condition_variable changed;
  bool first_started = false, release = false;
  std::vector<ShotWorker::Completion> done;
  {
    // The worker holds shot 1 until released; two more may wait.
    ShotWorker worker(
        &loop,
        [&](const CaptureLoop&, const ShotWorker::Completion& c) {
          if (c.shot_id != 1) return;
          std::unique_lock<std::mutex> lock(mutex);
          first_started = true;
          changed.notify_all();
          changed.wait(lock, [&] { return release; });
        },
        /*max_queued=*/2);
    const std::string missing = *dir_ + "/images/missing.png";  // fails fast: the queue is what is tested
    worker.Submit(1, missing, "");
    {
      std::unique_lock<std::mutex> lock(mutex);
      ASSERT_TRUE(changed.wait_for(lock, std::chrono::seconds(30), [&] { return first_started; }));
    }
    worker.Submit(2, missing, "");
    worker.Submit(3, missing, "");
    EXPECT_EQ(worker.FullWaits(), 0);
    std::atomic<bool> fourth_queued{false};
    std::thread submitter([&] {
      worker.Submit(4, missing, "");
      fourth_queued = true;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_FALSE(fourth_queued.load()) << "Submit returned while the queue was full";
    EXPECT_EQ(worker.Pending(), 3);
    {
      std::lock_guard<std::mutex> lock(mutex);
      release = true;
    }
    changed.notify_all();
    submitter.join();
    EXPECT_TRUE(fourth_queued.load());
    EXPECT_EQ(worker.FullWaits(), 1);
    worker.Drain();
    done = worker.Poll();
  }
  ASSERT_EQ(done.size(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(done[i].shot_id, i + 1);
}

TEST_F(CaptureLoopTest, BadOptionsAndAnEmptyModelFailClearly) {
  CaptureLoopOptions options = Options("bad");
  options.max_match_partners = 0;
  EXPECT_FALSE(CaptureLoop(options).Begin().ok());
  CaptureLoop loop(Options("empty"));
  ASSERT_TRUE(loop.Begin().ok());
  const Status finished = loop.Finish(*dir_ + "/empty_model");
  EXPECT_EQ(finished.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(finished.message().find("fewer than two shots"), std::string::npos);
  EXPECT_FALSE(loop.Volume().ok());
}

}  // namespace
}  // namespace viewsphere
