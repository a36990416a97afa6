// The model must start on a ring whose consecutive shots are too close for
// the 8° initial triangulation angle (renders of the synthetic world 7.5°
// apart, each shot matched with its predecessor only, as a walk-order policy
// does): COLMAP's fallback lowers the angle step by step. Without it (the
// control) the engine waits for ever.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/eval.h"
#include "recon/sfm/incremental_sfm.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

constexpr int kViews = 14;
constexpr double kStepDeg = 7.5;
constexpr double kDeg = M_PI / 180.0;

class InitialPairTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::string pattern = ::testing::TempDir() + "/initial_pair_XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = new std::string(pattern);
    const SyntheticWorld world{SyntheticSceneOptions()};
    StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
    ASSERT_TRUE(renderer.ok()) << renderer.status().ToString();
    const Eigen::AlignedBox3d bounds = world.ObjectBounds();
    const double distance = 2.6 * 0.5 * bounds.diagonal().norm();
    RenderOptions render;
    render.msaa_samples = 1;
    truth_ = new std::map<std::string, Rigid3d>();
    for (int i = 0; i < kViews; ++i) {
      const double az = i * kStepDeg * kDeg, el = 20.0 * kDeg;
      const Eigen::Vector3d eye = bounds.center() + distance * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                                               std::cos(el) * std::sin(az), std::sin(el));
      const Rigid3d pose = LookAt(eye, bounds.center(), Eigen::Vector3d::UnitZ());
      StatusOr<RenderResult> result = (*renderer)->Render(world, Intrinsics(), pose, render);
      ASSERT_TRUE(result.ok()) << result.status().ToString();
      const std::string name = "ring_" + std::to_string(i) + ".png";
      ASSERT_TRUE(cv::imwrite(*dir_ + "/" + name, result->image));
      (*truth_)[name] = pose;
    }
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete truth_;
  }
  static CameraIntrinsics Intrinsics() {
    CameraIntrinsics intrinsics;
    intrinsics.model = "PINHOLE";
    intrinsics.width = 640;
    intrinsics.height = 480;
    intrinsics.params = {560, 560, 320, 240};
    intrinsics.source = "synthetic";
    return intrinsics;
  }
  struct Run {
    std::vector<RegisterResult> first_attempts;
    int registered = 0;
    std::map<std::string, Rigid3d> poses;
    std::string init_message;
  };
  // The ring in order, each shot matched with its predecessor only; after a
  // registration the waiting / failed shots are tried again.
  static Run RunRing(int relaxations, const std::string& tag) {
    IncrementalSfmOptions options;
    options.workspace_dir = *dir_ + "/" + tag;
    options.known_intrinsics = Intrinsics();
    options.init_relaxations = relaxations;
    IncrementalSfm sfm(options);
    Run run;
    EXPECT_TRUE(sfm.Begin().ok());
    std::string previous;
    for (int i = 0; i < kViews; ++i) {
      StatusOr<ImageAddResult> added = sfm.AddImage(*dir_ + "/ring_" + std::to_string(i) + ".png");
      EXPECT_TRUE(added.ok()) << added.status().ToString();
      if (!added.ok()) return run;
      if (!previous.empty()) {
        EXPECT_TRUE(sfm.Match(added->name, {previous}).ok());
      }
      previous = added->name;
      StatusOr<RegisterResult> result = sfm.RegisterNext(added->name);
      EXPECT_TRUE(result.ok()) << result.status().ToString();
      if (!result.ok()) return run;
      run.first_attempts.push_back(*result);
      bool placed = result->outcome == RegisterOutcome::kRegistered ||
                    result->outcome == RegisterOutcome::kInitialized || !result->also_registered.empty();
      if (!result->also_registered.empty()) run.init_message = result->message;
      while (placed) {
        EXPECT_TRUE(sfm.Triangulate().ok());
        EXPECT_TRUE(sfm.Adjust(AdjustScope::kLocal).ok());
        placed = false;
        for (const std::string& name : sfm.UnregisteredImages()) {
          StatusOr<RegisterResult> retry = sfm.RegisterNext(name);
          EXPECT_TRUE(retry.ok());
          if (retry.ok() && retry->outcome == RegisterOutcome::kRegistered) placed = true;
        }
      }
    }
    if (sfm.HasModel()) {
      EXPECT_TRUE(sfm.Adjust(AdjustScope::kGlobal).ok());
    }
    run.registered = sfm.NumRegistered();
    run.poses = ModelPoses(sfm.model());
    return run;
  }
  static std::string* dir_;
  static std::map<std::string, Rigid3d>* truth_;
};
std::string* InitialPairTest::dir_ = nullptr;
std::map<std::string, Rigid3d>* InitialPairTest::truth_ = nullptr;

TEST_F(InitialPairTest, RingWithStepsBelowTheInitialAngleWaitsWithoutRelaxation) {
  const Run run = RunRing(0, "strict");
  EXPECT_EQ(run.registered, 0);
  // The premise: every consecutive pair is strong but narrower than 8°.
  ASSERT_EQ(run.first_attempts.size(), static_cast<size_t>(kViews));
  for (int i = 1; i < kViews; ++i) {
    const RegisterResult& r = run.first_attempts[i];
    EXPECT_EQ(r.outcome, RegisterOutcome::kWaitingForBaseline) << r.message;
    EXPECT_GE(r.stats.best_inlier_matches, 100) << r.name;
    EXPECT_GT(r.triangulation_angle_deg, 2.0) << r.name;
    EXPECT_LT(r.triangulation_angle_deg, 8.0) << r.name;
    std::printf("%s: %d inliers with its predecessor, %.2f deg\n", r.name.c_str(), r.stats.best_inlier_matches,
                r.triangulation_angle_deg);
  }
}

TEST_F(InitialPairTest, RingWithStepsBelowTheInitialAngleInitializesWithTheLoweredAngleAndRegistersAll) {
  const Run run = RunRing(2, "relaxed");
  std::printf("%s\n", run.init_message.c_str());
  EXPECT_NE(run.init_message.find("thresholds halved"), std::string::npos) << run.init_message;
  EXPECT_EQ(run.registered, kViews);
  StatusOr<PoseErrors> errors = ComparePoses(run.poses, *truth_);
  ASSERT_TRUE(errors.ok()) << errors.status().ToString();
  std::printf("%d/%d registered, median rotation error %.3f deg, max %.3f deg\n", run.registered, kViews,
              errors->median_rotation_deg, errors->max_rotation_deg);
  EXPECT_EQ(errors->num_compared, kViews);
  EXPECT_LE(errors->median_rotation_deg, 0.2);
  EXPECT_LE(errors->max_rotation_deg, 0.5);
}

}  // namespace
}  // namespace viewsphere
