#include "guidance/capture_loop.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <map>
#include <mutex>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "guidance/shot_worker.h"
#include "recon/sfm/eval.h"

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
    object_bounds_ = new Eigen::AlignedBox3d(world.ObjectBounds());
    true_poses_ = new std::map<std::string, Rigid3d>();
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
      const Rigid3d cam_from_world = LookAt(eye, bounds.center(), Eigen::Vector3d::UnitZ());
      (*true_poses_)["view_" + std::to_string(i) + ".png"] = cam_from_world;
      auto result = (*renderer)->Render(world, *intrinsics_, cam_from_world, render);
      ASSERT_TRUE(result.ok());
      ASSERT_TRUE(cv::imwrite(Image(i), result->image));
    }
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete intrinsics_;
    delete object_bounds_;
    delete true_poses_;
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
  static Eigen::AlignedBox3d* object_bounds_;          // world frame, metres
  static std::map<std::string, Rigid3d>* true_poses_;  // cam_from_world of each render
};
std::string* CaptureLoopTest::dir_ = nullptr;
CameraIntrinsics* CaptureLoopTest::intrinsics_ = nullptr;
Eigen::AlignedBox3d* CaptureLoopTest::object_bounds_ = nullptr;
std::map<std::string, Rigid3d>* CaptureLoopTest::true_poses_ = nullptr;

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
  // The object volume, taken to the world by the similarity that aligns the
  // model's cameras with the true ones: its z is the world's up, its centre
  // is the object's, and its box holds the object's box without being much
  // larger (the volume dense and cleanup work in).
  auto volume = loop.Volume();
  ASSERT_TRUE(volume.ok()) << volume.status().ToString();
  auto errors = ComparePoses(ModelPoses(loop.sfm().model()), *true_poses_);
  ASSERT_TRUE(errors.ok()) << errors.status().ToString();
  const Similarity3d& world_from_model = errors->alignment;
  const Eigen::Vector3d up = world_from_model.rotation * volume->model_from_object.col(2);
  EXPECT_LT(std::acos(std::min(1.0, up.z())) * 180.0 / M_PI, 3.0) << up.transpose();
  const Eigen::Vector3d object_size = object_bounds_->sizes();
  const Eigen::Vector3d center_error = world_from_model.Apply(volume->center) - object_bounds_->center();
  EXPECT_LT(center_error.norm(), 0.15 * object_size.norm()) << center_error.transpose();
  Eigen::AlignedBox3d volume_in_world;  // the volume's box, axis-aligned in the world
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d x((corner & 1) ? volume->box_max.x() : volume->box_min.x(),
                            (corner & 2) ? volume->box_max.y() : volume->box_min.y(),
                            (corner & 4) ? volume->box_max.z() : volume->box_min.z());
    volume_in_world.extend(world_from_model.Apply(volume->center + volume->model_from_object * x));
  }
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d x_world = object_bounds_->corner(static_cast<Eigen::AlignedBox3d::CornerType>(corner));
    const Eigen::Vector3d x_model =
        world_from_model.rotation.transpose() * (x_world - world_from_model.translation) / world_from_model.scale;
    EXPECT_TRUE(volume->Contains(x_model, 0.05)) << "object corner " << x_world.transpose() << " outside the volume "
                                                 << volume_in_world.min().transpose() << " .. "
                                                 << volume_in_world.max().transpose();
  }
  const Eigen::Vector3d ratio = volume_in_world.sizes().cwiseQuotient(object_size);
  std::printf("volume: up %.2f deg from world z, centre %.3f of the object diagonal off, size / object %.2f %.2f %.2f\n",
              std::acos(std::min(1.0, up.z())) * 180.0 / M_PI, center_error.norm() / object_size.norm(), ratio.x(),
              ratio.y(), ratio.z());
  EXPECT_LT(ratio.maxCoeff(), 2.0) << "volume / object size per world axis: " << ratio.transpose();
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
