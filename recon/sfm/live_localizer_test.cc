// Live localization against a model the SfM engine built from a ring of
// synthetic renders (640x480, 30° steps): a held-out frame between two model
// views is placed where the engine's own registration of it puts it and is
// predicted to register; frames looking away or of another scene are not
// localized; Update racing Localize from another thread; bad input.
#include "recon/sfm/live_localizer.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/eval.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr double kDeg = M_PI / 180.0;
constexpr int kWidth = 640;
constexpr int kHeight = 480;
constexpr double kFocalPx = 560.0;
constexpr double kElevationDeg = 20.0;
constexpr double kStepDeg = 30.0;
constexpr int kModelViews = 8;             // azimuths 0, 30, ..., 210
constexpr double kHeldOutAzimuthDeg = 105; // between the views at 90 and 120

const std::string kDatasets = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";

std::string MakeTempDir(const std::string& tag) {
  std::string pattern = ::testing::TempDir() + "/live_" + tag + "_XXXXXX";
  VS_CHECK(::mkdtemp(pattern.data()) != nullptr);
  return pattern;
}

CameraIntrinsics Intrinsics(int width, int height) {
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = kWidth;
  intrinsics.height = kHeight;
  intrinsics.params = {kFocalPx, kFocalPx, 0.5 * kWidth, 0.5 * kHeight};
  intrinsics.source = "synthetic";
  return intrinsics.Scaled(width, height);
}

double RotationAngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return Eigen::AngleAxisd(a.conjugate() * b).angle() / kDeg;
}

// One world, one renderer and one engine model for all tests (textures and
// the model take seconds to build).
class LiveLocalizerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    world_ = new SyntheticWorld(SyntheticSceneOptions());
    StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
    ASSERT_TRUE(renderer.ok()) << renderer.status().ToString();
    renderer_ = renderer->release();
    dir_ = new std::string(MakeTempDir("ring"));
    const Eigen::AlignedBox3d bounds = world_->ObjectBounds();
    center_ = new Eigen::Vector3d(bounds.center());
    // The object fills ~60 % of the image height (as the synthetic session does).
    distance_m_ = std::max(bounds.sizes().z(), 0.6 * bounds.sizes().head<2>().norm()) * kFocalPx / (0.6 * kHeight);

    IncrementalSfmOptions options;
    options.workspace_dir = *dir_ + "/workspace";
    options.known_intrinsics = Intrinsics(kWidth, kHeight);
    sfm_ = new IncrementalSfm(options);
    ASSERT_TRUE(sfm_->Begin().ok());
    std::vector<std::string> added;
    for (int v = 0; v < kModelViews; ++v) {
      const std::string path = RenderToFile(RingPose(v * kStepDeg), kWidth, kHeight, "view" + std::to_string(v));
      ASSERT_FALSE(path.empty());
      StatusOr<ImageAddResult> add = sfm_->AddImage(path);
      ASSERT_TRUE(add.ok()) << add.status().ToString();
      ASSERT_TRUE(sfm_->Match(add->name, added).ok());
      added.push_back(add->name);
      StatusOr<RegisterResult> result = sfm_->RegisterNext(add->name);
      ASSERT_TRUE(result.ok()) << result.status().ToString();
      if (result->outcome == RegisterOutcome::kRegistered || result->outcome == RegisterOutcome::kInitialized) {
        ASSERT_TRUE(sfm_->Triangulate().ok());
        ASSERT_TRUE(sfm_->Adjust(AdjustScope::kLocal).ok());
      }
    }
    ASSERT_TRUE(sfm_->Adjust(AdjustScope::kGlobal).ok());
    ASSERT_EQ(sfm_->NumRegistered(), kModelViews) << "the ring must register completely for these tests";
  }

  static void TearDownTestSuite() {
    delete sfm_;
    delete renderer_;
    delete world_;
    delete center_;
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
  }

  // Camera on the ring at `azimuth_deg`, looking at the object centre.
  static Rigid3d RingPose(double azimuth_deg, double distance_factor = 1.0) {
    const double az = azimuth_deg * kDeg, el = kElevationDeg * kDeg;
    const Eigen::Vector3d eye =
        *center_ + distance_factor * distance_m_ *
                       Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    return LookAt(eye, *center_, Eigen::Vector3d::UnitZ());
  }

  static cv::Mat Render(const Rigid3d& cam_from_world, int width, int height) {
    RenderOptions options;
    options.msaa_samples = 1;
    StatusOr<RenderResult> render = renderer_->Render(*world_, Intrinsics(width, height), cam_from_world, options);
    EXPECT_TRUE(render.ok()) << render.status().ToString();
    return render.ok() ? render->image : cv::Mat();
  }

  static std::string RenderToFile(const Rigid3d& cam_from_world, int width, int height, const std::string& stem) {
    const cv::Mat image = Render(cam_from_world, width, height);
    const std::string path = *dir_ + "/" + stem + ".png";
    if (image.empty() || !cv::imwrite(path, image)) return "";
    return path;
  }

  // Ring radius in the model's gauge, from the two first views (30° apart).
  static double ModelRingRadius() {
    const std::vector<std::string> names = sfm_->RegisteredImages();
    const Eigen::Vector3d c0 = CameraCenter(sfm_->model().FindImageByName("view0.png")->cam_from_world);
    const Eigen::Vector3d c1 = CameraCenter(sfm_->model().FindImageByName("view1.png")->cam_from_world);
    return (c0 - c1).norm() / (2.0 * std::sin(0.5 * kStepDeg * kDeg));
  }

  // Rotation (degrees) and camera-centre (metres) errors of `estimate`, a pose
  // in the model's gauge, against the world pose `truth`, through the
  // similarity that maps the model's ring views onto their rendered poses.
  static std::pair<double, double> ErrorsAgainstTruth(const Rigid3d& estimate, const Rigid3d& truth) {
    std::map<std::string, Rigid3d> rendered;
    for (int v = 0; v < kModelViews; ++v) rendered["view" + std::to_string(v) + ".png"] = RingPose(v * kStepDeg);
    StatusOr<PoseErrors> ring = ComparePoses(ModelPoses(sfm_->model()), rendered);
    EXPECT_TRUE(ring.ok()) << ring.status().ToString();
    if (!ring.ok()) return {1e9, 1e9};
    const Similarity3d& world_from_model = ring->alignment;
    const Eigen::Matrix3d cam_from_world =
        estimate.rotation.toRotationMatrix() * world_from_model.rotation.transpose();
    const double rotation_deg =
        Eigen::AngleAxisd(truth.rotation.toRotationMatrix().transpose() * cam_from_world).angle() / kDeg;
    const double centre_m = (world_from_model.Apply(CameraCenter(estimate)) - CameraCenter(truth)).norm();
    return {rotation_deg, centre_m};
  }

  static SyntheticWorld* world_;
  static Renderer* renderer_;
  static std::string* dir_;
  static Eigen::Vector3d* center_;
  static double distance_m_;
  static IncrementalSfm* sfm_;
};

SyntheticWorld* LiveLocalizerTest::world_ = nullptr;
Renderer* LiveLocalizerTest::renderer_ = nullptr;
std::string* LiveLocalizerTest::dir_ = nullptr;
Eigen::Vector3d* LiveLocalizerTest::center_ = nullptr;
double LiveLocalizerTest::distance_m_ = 0.0;
IncrementalSfm* LiveLocalizerTest::sfm_ = nullptr;

TEST_F(LiveLocalizerTest, HeldOutFrameIsPlacedWhereTheEngineRegistersIt) {
  LiveLocalizer live;
  ASSERT_TRUE(live.Update(*sfm_).ok());
  EXPECT_EQ(live.IndexVersion(), 1u);
  EXPECT_GT(live.NumIndexedPoints(), 500);

  const Rigid3d truth = RingPose(kHeldOutAzimuthDeg);
  const cv::Mat frame = Render(truth, kWidth, kHeight);
  StatusOr<LivePose> pose = live.Localize(frame);
  ASSERT_TRUE(pose.ok()) << pose.status().ToString();
  ASSERT_TRUE(pose->localized) << pose->message;
  EXPECT_TRUE(pose->would_register) << pose->message;
  EXPECT_THAT(pose->message, HasSubstr("would register"));
  EXPECT_GE(pose->num_inliers, 20);
  EXPECT_GT(pose->num_keypoints, pose->num_matches);
  EXPECT_GE(pose->num_matches, pose->num_inliers);
  EXPECT_NEAR(pose->inlier_ratio, static_cast<double>(pose->num_inliers) / pose->num_matches, 1e-12);
  EXPECT_TRUE(pose->nearest_image_name == "view3.png" || pose->nearest_image_name == "view4.png")
      << pose->nearest_image_name;
  EXPECT_NEAR(pose->angle_to_nearest_deg, 15.0, 3.0);
  EXPECT_GT(pose->seconds, 0.0);

  // A larger preview (same aspect ratio) is downscaled to 640 px with scaled intrinsics.
  StatusOr<LivePose> large = live.Localize(Render(truth, 960, 720));
  ASSERT_TRUE(large.ok()) << large.status().ToString();
  ASSERT_TRUE(large->localized) << large->message;

  // The engine's own registration of the same frame is the reference.
  const std::string path = *dir_ + "/heldout.png";
  ASSERT_TRUE(cv::imwrite(path, frame));
  StatusOr<ImageAddResult> add = sfm_->AddImage(path);
  ASSERT_TRUE(add.ok()) << add.status().ToString();
  ASSERT_TRUE(sfm_->Match(add->name, sfm_->RegisteredImages()).ok());
  StatusOr<RegisterResult> registered = sfm_->RegisterNext(add->name);
  ASSERT_TRUE(registered.ok()) << registered.status().ToString();
  ASSERT_EQ(registered->outcome, RegisterOutcome::kRegistered) << registered->message;
  const Rigid3d engine = sfm_->model().FindImageByName(add->name)->cam_from_world;
  ASSERT_TRUE(sfm_->Remove(add->name).ok());

  // Against the truth, the pose `truth` the frame was rendered from.
  for (const LivePose* p : {&*pose, &*large}) {
    const auto [rotation_deg, centre_m] = ErrorsAgainstTruth(p->cam_from_world, truth);
    std::printf("live pose at %d px: rotation error %.4f deg, centre error %.5f m (%.3f %% of the %.3f m distance)\n",
                p == &*pose ? kWidth : 960, rotation_deg, centre_m, 100.0 * centre_m / distance_m_, distance_m_);
    // Measured: 0.017° / 0.015 % at 640 px, 0.020° / 0.020 % at 960 px.
    EXPECT_LT(rotation_deg, 0.1) << (p == &*pose ? "640 px" : "960 px");
    EXPECT_LT(centre_m, 0.002 * distance_m_) << (p == &*pose ? "640 px" : "960 px");
  }

  const double radius = ModelRingRadius();
  for (const LivePose* p : {&*pose, &*large}) {
    // The engine places the full-size shot from its 4000 keypoints; the live pose must agree closely.
    EXPECT_LT(RotationAngleDeg(p->cam_from_world.rotation, engine.rotation), 0.1);
    EXPECT_LT((CameraCenter(p->cam_from_world) - CameraCenter(engine)).norm(), 0.004 * radius);
  }
}

TEST_F(LiveLocalizerTest, FramesLookingAwayOrOfAnotherSceneAreNotLocalized) {
  LiveLocalizer live;
  ASSERT_TRUE(live.Update(*sfm_).ok());

  // From the held-out position, turned 180° to face the room (no object in view).
  const Rigid3d toward = RingPose(kHeldOutAzimuthDeg);
  const Eigen::Vector3d eye = CameraCenter(toward);
  const Eigen::Vector3d away = eye + (eye - *center_).cwiseProduct(Eigen::Vector3d(1, 1, 0));
  StatusOr<LivePose> looking_away = live.Localize(Render(LookAt(eye, away, Eigen::Vector3d::UnitZ()), kWidth, kHeight));
  ASSERT_TRUE(looking_away.ok()) << looking_away.status().ToString();
  EXPECT_FALSE(looking_away->localized) << looking_away->message;
  EXPECT_FALSE(looking_away->would_register);
  EXPECT_THAT(looking_away->message, HasSubstr("move back toward the last shot"));

  // Looking straight up: nothing rendered there at all.
  StatusOr<LivePose> up = live.Localize(
      Render(LookAt(eye, eye + Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX()), kWidth, kHeight));
  ASSERT_TRUE(up.ok()) << up.status().ToString();
  EXPECT_FALSE(up->localized);
  EXPECT_FALSE(up->would_register);
  EXPECT_THAT(up->message, HasSubstr("aim at the object"));

  // Another scene: a real photo of the Middlebury temple (640x480, same aspect ratio).
  const cv::Mat temple = cv::imread(kDatasets + "/middlebury_templeSparseRing/templeSR0001.png", cv::IMREAD_COLOR);
  ASSERT_FALSE(temple.empty()) << "templeSparseRing is missing from " << kDatasets;
  StatusOr<LivePose> other = live.Localize(temple);
  ASSERT_TRUE(other.ok()) << other.status().ToString();
  EXPECT_GT(other->num_keypoints, 100);
  EXPECT_FALSE(other->localized) << other->message;
  EXPECT_FALSE(other->would_register);
}

TEST_F(LiveLocalizerTest, UpdateFromTheSfmThreadWhileThePreviewThreadLocalizes) {
  LiveLocalizer live;
  ASSERT_TRUE(live.Update(*sfm_).ok());
  const cv::Mat frame = Render(RingPose(kHeldOutAzimuthDeg), kWidth, kHeight);
  const std::vector<std::string> extras = {RenderToFile(RingPose(135.0), kWidth, kHeight, "extra135"),
                                           RenderToFile(RingPose(75.0), kWidth, kHeight, "extra75")};

  std::atomic<bool> stop{false};
  std::atomic<int> localized{0};
  std::atomic<int> failures{0};
  std::atomic<bool> versions_monotonic{true};
  std::thread preview([&] {
    uint64_t last_version = 0;
    // At least a few frames even if the SfM thread finishes first.
    for (int i = 0; !stop.load() || i < 4; ++i) {
      StatusOr<LivePose> pose = live.Localize(frame);
      if (!pose.ok() || !pose->localized) {
        ++failures;
        continue;
      }
      ++localized;
      if (pose->index_version < last_version) versions_monotonic = false;
      last_version = pose->index_version;
    }
  });

  // The SfM worker: register a shot, update the live index, take the shot
  // out again, update again (the model ends as it started).
  int updates = 1;
  for (const std::string& path : extras) {
    ASSERT_FALSE(path.empty());
    StatusOr<ImageAddResult> add = sfm_->AddImage(path);
    ASSERT_TRUE(add.ok()) << add.status().ToString();
    ASSERT_TRUE(sfm_->Match(add->name, sfm_->RegisteredImages()).ok());
    StatusOr<RegisterResult> result = sfm_->RegisterNext(add->name);
    ASSERT_TRUE(result.ok());
    EXPECT_EQ(result->outcome, RegisterOutcome::kRegistered) << result->message;
    ASSERT_TRUE(live.Update(*sfm_).ok());
    ++updates;
    ASSERT_TRUE(sfm_->Remove(add->name).ok());
    ASSERT_TRUE(live.Update(*sfm_).ok());
    ++updates;
  }
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(live.Update(*sfm_).ok());
    ++updates;
  }
  stop = true;
  preview.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_GE(localized.load(), 4);
  EXPECT_TRUE(versions_monotonic.load());
  EXPECT_EQ(live.IndexVersion(), static_cast<uint64_t>(updates));
  EXPECT_EQ(sfm_->NumRegistered(), kModelViews);
}

TEST_F(LiveLocalizerTest, BadInputGivesAClearStatus) {
  LiveLocalizer live;
  const cv::Mat frame = Render(RingPose(kHeldOutAzimuthDeg), kWidth, kHeight);
  StatusOr<LivePose> before = live.Localize(frame);
  ASSERT_FALSE(before.ok());
  EXPECT_EQ(before.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(before.status().message(), HasSubstr("no model"));
  EXPECT_FALSE(live.HasIndex());

  // An engine with no model yet: Update refuses and leaves the index alone.
  IncrementalSfmOptions options;
  options.workspace_dir = *dir_ + "/empty_workspace";
  IncrementalSfm empty(options);
  ASSERT_TRUE(empty.Begin().ok());
  Status update = live.Update(empty);
  EXPECT_EQ(update.code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(update.message(), HasSubstr("register two shots"));
  EXPECT_EQ(live.IndexVersion(), 0u);

  ASSERT_TRUE(live.Update(*sfm_).ok());
  StatusOr<LivePose> empty_frame = live.Localize(cv::Mat());
  EXPECT_EQ(empty_frame.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(empty_frame.status().message(), HasSubstr("empty"));
  StatusOr<LivePose> square = live.Localize(cv::Mat(480, 480, CV_8UC3, cv::Scalar(0, 0, 0)));
  EXPECT_EQ(square.status().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(square.status().message(), HasSubstr("aspect ratio"));
  cv::Mat as_float;
  frame.convertTo(as_float, CV_32FC3);
  StatusOr<LivePose> wrong_type = live.Localize(as_float);
  EXPECT_EQ(wrong_type.status().code(), StatusCode::kInvalidArgument);
  // Gray frames are fine.
  cv::Mat gray;
  cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
  StatusOr<LivePose> from_gray = live.Localize(gray);
  ASSERT_TRUE(from_gray.ok());
  EXPECT_TRUE(from_gray->localized) << from_gray->message;

  // Cleared (the model was rebuilt without a removed shot): as before the first Update, and the next
  // index is still newer than the dropped one.
  live.Clear();
  EXPECT_FALSE(live.HasIndex());
  EXPECT_EQ(live.Localize(frame).status().code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(live.Update(*sfm_).ok());
  EXPECT_EQ(live.IndexVersion(), 2u);

  LiveLocalizerOptions bad;
  bad.max_image_size = 10;
  EXPECT_EQ(bad.Check().code(), StatusCode::kInvalidArgument);
  bad = LiveLocalizerOptions();
  bad.min_inliers_to_predict = 2;
  EXPECT_EQ(bad.Check().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(LiveLocalizerOptions().Check().ok());
}

// The FLANN path finds the same pose as the exact matcher on this model.
TEST_F(LiveLocalizerTest, FlannMatcherAgreesWithBruteForce) {
  LiveLocalizerOptions flann_options;
  flann_options.matcher = LiveMatcher::kFlann;
  LiveLocalizer flann(flann_options);
  LiveLocalizerOptions exact_options;
  exact_options.matcher = LiveMatcher::kBruteForce;
  LiveLocalizer exact(exact_options);
  ASSERT_TRUE(flann.Update(*sfm_).ok());
  ASSERT_TRUE(exact.Update(*sfm_).ok());
  const cv::Mat frame = Render(RingPose(kHeldOutAzimuthDeg), kWidth, kHeight);
  StatusOr<LivePose> a = flann.Localize(frame);
  StatusOr<LivePose> b = exact.Localize(frame);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE(a->localized && b->localized) << a->message << " / " << b->message;
  EXPECT_TRUE(a->would_register);
  EXPECT_GE(a->num_inliers, b->num_inliers / 2);
  EXPECT_LT(RotationAngleDeg(a->cam_from_world.rotation, b->cam_from_world.rotation), 0.5);
  EXPECT_LT((CameraCenter(a->cam_from_world) - CameraCenter(b->cam_from_world)).norm(), 0.02 * ModelRingRadius());
}

}  // namespace
}  // namespace viewsphere
