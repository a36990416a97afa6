// Live feedback on synthesized preview frames and live poses: a good frame at
// a good pose says nothing; a dark, a white or a blurred frame (after sharp
// ones), and poses too far, too close, looking past the object, facing away
// or rolled over each give exactly their item.
#include "guidance/live_feedback.h"

#include <chrono>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Kinds = std::vector<LiveFeedbackKind>;

Kinds KindsOf(const LiveFeedbackReport& report) {
  Kinds kinds;
  for (const LiveFeedbackItem& item : report.items) kinds.push_back(item.kind);
  return kinds;
}

std::string Describe(const LiveFeedbackReport& report) {
  std::string text = "luma " + std::to_string(report.mean_luma) + ", relative sharpness " +
                     std::to_string(report.relative_sharpness) + ", distance ratio " +
                     std::to_string(report.distance_ratio) + ", off axis " + std::to_string(report.off_axis_deg) +
                     ", roll " + std::to_string(report.roll_deg) + ", apparent radius " +
                     std::to_string(report.apparent_radius) + "; items:";
  for (const LiveFeedbackItem& item : report.items) text += std::string(" [") + item.message + "]";
  return text;
}

// A textured BGR frame like a camera's of a textured object (mean grey ~120,
// detail at a few pixels), seeded.
cv::Mat TexturedFrame(int width, int height, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat noise(height / 4, width / 4, CV_8UC3);
  rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(120), cv::Scalar::all(40));
  cv::Mat frame;
  cv::resize(noise, frame, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  return frame;
}

CameraIntrinsics Camera640() {
  CameraIntrinsics camera;
  camera.model = "PINHOLE";
  camera.width = 640;
  camera.height = 480;
  camera.params = {500.0, 500.0, 320.0, 240.0};  // half field of view: 32.6° across, 25.6° up
  camera.source = "user";
  return camera;
}

// The object at the origin, radius 1, z up.
ObjectFrame UnitFrame() { return ObjectFrame(); }

// A camera at `azimuth`/`elevation` (degrees), `distance` radii, looking at
// the centre turned `pan_deg` to its right and rolled `roll_deg` about its axis.
Rigid3d RingCamera(double azimuth, double elevation, double distance, double pan_deg = 0.0, double roll_deg = 0.0) {
  SphericalPose pose;
  pose.azimuth_deg = azimuth;
  pose.elevation_deg = elevation;
  pose.distance = distance;
  const Rigid3d upright = LookAt(PositionFromSpherical(pose), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
  // Turning the camera right by pan: rotating its frame about its own y (down) axis.
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(-pan_deg * kPi / 180.0, Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(roll_deg * kPi / 180.0, Eigen::Vector3d::UnitZ()));
  return Rigid3d(turn * upright.rotation, turn * upright.translation);
}

LivePose Localized(const Rigid3d& cam_from_world) {
  LivePose live;
  live.localized = true;
  live.would_register = true;
  live.cam_from_world = cam_from_world;
  return live;
}

// The next ring step from azimuth 0 at 4 radii.
Hint RingHint(const ObjectFrame& frame) {
  Hint hint;
  hint.kind = HintKind::kHorizontal;
  hint.has_target = true;
  hint.from = {0.0, 10.0, 4.0};
  hint.target = {30.0, 10.0, 4.0};
  FinishHint(frame, HintOptions(), &hint);
  return hint;
}

class LiveFeedbackTest : public ::testing::Test {
 protected:
  // Feeds five sharp frames so the relative sharpness has a reference.
  void SetUp() override {
    for (int i = 0; i < 5; ++i) {
      const LiveFeedbackReport report = feedback_.Evaluate(TexturedFrame(640, 480, 100 + i), nullptr, nullptr, hint_,
                                                           &camera_);
      ASSERT_TRUE(report.items.empty()) << Describe(report);
    }
  }
  LiveFeedbackReport At(const Rigid3d& cam_from_world, const cv::Mat& image = cv::Mat()) {
    const LivePose live = Localized(cam_from_world);
    return feedback_.Evaluate(image.empty() ? TexturedFrame(640, 480, 7) : image, &live, &frame_, hint_, &camera_);
  }
  LiveFeedback feedback_;
  ObjectFrame frame_ = UnitFrame();
  Hint hint_ = RingHint(frame_);
  CameraIntrinsics camera_ = Camera640();
};

TEST_F(LiveFeedbackTest, AGoodFrameAtAGoodPoseSaysNothing) {
  const LiveFeedbackReport report = At(RingCamera(0.0, 10.0, 4.0));
  EXPECT_EQ(KindsOf(report), Kinds{}) << Describe(report);
  EXPECT_TRUE(report.geometry);
  EXPECT_TRUE(report.object_in_view);
  EXPECT_NEAR(report.distance_ratio, 1.0, 1e-9);
  EXPECT_NEAR(report.relative_sharpness, 1.0, 0.3);
  // A portrait hold (90° roll) is fine too, and so is a camera a little off the hint's distance.
  EXPECT_EQ(KindsOf(At(RingCamera(0.0, 10.0, 4.0, 0.0, 90.0))), Kinds{});
  EXPECT_EQ(KindsOf(At(RingCamera(20.0, 30.0, 5.0, 10.0))), Kinds{});
}

TEST_F(LiveFeedbackTest, ADarkFrameIsTooDark) {
  cv::Mat dark;
  TexturedFrame(640, 480, 8).convertTo(dark, -1, 0.25);  // mean ~30
  const LiveFeedbackReport report = At(RingCamera(0.0, 10.0, 4.0), dark);
  EXPECT_EQ(KindsOf(report), Kinds{LiveFeedbackKind::kTooDark}) << Describe(report);
  EXPECT_EQ(report.items[0].message, "too dark: add light or open the aperture");
  EXPECT_LT(report.mean_luma, 40.0);
}

TEST_F(LiveFeedbackTest, AWashedOutFrameIsTooBright) {
  cv::Mat bright;
  TexturedFrame(640, 480, 9).convertTo(bright, -1, 1.0, 120.0);
  const LiveFeedbackReport report = At(RingCamera(0.0, 10.0, 4.0), bright);
  EXPECT_EQ(KindsOf(report), Kinds{LiveFeedbackKind::kTooBright}) << Describe(report);
  EXPECT_GT(report.clipped_high, 0.08);
}

TEST_F(LiveFeedbackTest, ABlurredFrameAfterSharpOnesIsBlurred) {
  cv::Mat blurred;
  cv::GaussianBlur(TexturedFrame(640, 480, 10), blurred, cv::Size(), 4.0);
  const LiveFeedbackReport report = At(RingCamera(0.0, 10.0, 4.0), blurred);
  EXPECT_EQ(KindsOf(report), Kinds{LiveFeedbackKind::kBlurred}) << Describe(report);
  EXPECT_LT(report.relative_sharpness, 0.45);
  EXPECT_EQ(report.items[0].message.rfind("blurred: hold still", 0), 0u) << report.items[0].message;
  // The next sharp frame is fine again: the blurred one did not drag the reference down.
  EXPECT_EQ(KindsOf(At(RingCamera(0.0, 10.0, 4.0))), Kinds{});
}

TEST(LiveFeedbackHistoryTest, WithoutRecentFramesBlurIsNotJudged) {
  LiveFeedback feedback;
  cv::Mat blurred;
  cv::GaussianBlur(TexturedFrame(640, 480, 11), blurred, cv::Size(), 4.0);
  const LiveFeedbackReport report = feedback.Evaluate(blurred, nullptr, nullptr, Hint(), nullptr);
  EXPECT_EQ(KindsOf(report), Kinds{}) << Describe(report);
  EXPECT_FALSE(report.geometry);
}

TEST_F(LiveFeedbackTest, TooFarAndTooCloseAgainstTheHintsDistance) {
  const LiveFeedbackReport far = At(RingCamera(0.0, 10.0, 8.0));
  EXPECT_EQ(KindsOf(far), Kinds{LiveFeedbackKind::kTooFar}) << Describe(far);
  EXPECT_EQ(far.items[0].message, "too far: move closer (to about 50% of your distance from the object)");
  const LiveFeedbackReport close = At(RingCamera(0.0, 10.0, 2.0));
  EXPECT_EQ(KindsOf(close), Kinds{LiveFeedbackKind::kTooClose}) << Describe(close);
  EXPECT_EQ(close.items[0].message, "too close: step back (to about 2.0\u00d7 your distance from the object)");
}

TEST_F(LiveFeedbackTest, WithoutAHintTargetTheObjectsApparentSizeDecides) {
  hint_ = Hint();
  hint_.kind = HintKind::kComplete;
  EXPECT_EQ(KindsOf(At(RingCamera(0.0, 10.0, 4.0))), Kinds{});
  EXPECT_EQ(KindsOf(At(RingCamera(0.0, 10.0, 1.2))), Kinds{LiveFeedbackKind::kTooClose});
  EXPECT_EQ(KindsOf(At(RingCamera(0.0, 10.0, 40.0))), Kinds{LiveFeedbackKind::kTooFar});
}

TEST_F(LiveFeedbackTest, LookingPastTheObjectPutsItOutOfView) {
  // 40° to the right: past the 32.6° half field of view, not yet facing away (50°).
  const LiveFeedbackReport report = At(RingCamera(0.0, 10.0, 4.0, 40.0));
  EXPECT_EQ(KindsOf(report), Kinds{LiveFeedbackKind::kObjectNotInView}) << Describe(report);
  EXPECT_FALSE(report.object_in_view);
  EXPECT_NEAR(report.off_axis_deg, 40.0, 1e-6);
  // 25° is still in view.
  EXPECT_EQ(KindsOf(At(RingCamera(0.0, 10.0, 4.0, 25.0))), Kinds{});
  // Without intrinsics the assumed 60° field of view (30° each side) decides the same.
  const LivePose live = Localized(RingCamera(0.0, 10.0, 4.0, 40.0));
  EXPECT_EQ(KindsOf(feedback_.Evaluate(TexturedFrame(640, 480, 12), &live, &frame_, hint_, nullptr)),
            Kinds{LiveFeedbackKind::kObjectNotInView});
}

TEST_F(LiveFeedbackTest, TurnedAwayFacesAway) {
  for (const double pan : {90.0, 180.0}) {
    const LiveFeedbackReport report = At(RingCamera(0.0, 10.0, 4.0, pan));
    EXPECT_EQ(KindsOf(report), Kinds{LiveFeedbackKind::kFacingAway}) << pan << ": " << Describe(report);
    EXPECT_FALSE(report.object_in_view) << pan;
  }
}

TEST_F(LiveFeedbackTest, RolledOverIsUpsideDown) {
  const LiveFeedbackReport report = At(RingCamera(0.0, 10.0, 4.0, 0.0, 180.0));
  EXPECT_EQ(KindsOf(report), Kinds{LiveFeedbackKind::kUpsideDown}) << Describe(report);
  EXPECT_EQ(report.items[0].message, "upside down: turn the camera over (held 180\u00b0 from upright)");
  // Several at once, in their order: dark, then the view, then the distance.
  cv::Mat dark;
  TexturedFrame(640, 480, 13).convertTo(dark, -1, 0.2);
  EXPECT_EQ(KindsOf(At(RingCamera(0.0, 10.0, 9.0, 0.0, 170.0), dark)),
            (Kinds{LiveFeedbackKind::kTooDark, LiveFeedbackKind::kUpsideDown, LiveFeedbackKind::kTooFar}));
}

TEST_F(LiveFeedbackTest, NotLocalizedGivesNoGeometricFeedback) {
  LivePose lost = Localized(RingCamera(0.0, 10.0, 4.0, 180.0));
  lost.localized = false;
  const LiveFeedbackReport report = feedback_.Evaluate(TexturedFrame(640, 480, 14), &lost, &frame_, hint_, &camera_);
  EXPECT_EQ(KindsOf(report), Kinds{}) << Describe(report);
  EXPECT_FALSE(report.geometry);
}

TEST(LiveFeedbackCostTest, AFullHdFrameIsCheap) {
  // 1280x720 at 30 fps on one core must leave most of the frame's 33 ms: far below 10 ms each here
  // (about 1 ms on the 2-core machine), with room for sanitizer builds.
  LiveFeedback feedback;
  const cv::Mat frame = TexturedFrame(1280, 720, 15);
  const LivePose live = Localized(RingCamera(0.0, 10.0, 4.0));
  const ObjectFrame object = UnitFrame();
  const Hint hint = RingHint(object);
  const auto start = std::chrono::steady_clock::now();
  constexpr int kFrames = 30;
  for (int i = 0; i < kFrames; ++i) feedback.Evaluate(frame, &live, &object, hint, nullptr);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count() / kFrames;
  RecordProperty("ms_per_frame", std::to_string(ms));
  EXPECT_LT(ms, 10.0);
}

TEST(LiveFeedbackOptionsTest, CheckRefusesNonsense) {
  EXPECT_TRUE(LiveFeedbackOptions().Check().ok());
  LiveFeedbackOptions options;
  options.min_distance_ratio = 1.2;
  EXPECT_FALSE(options.Check().ok());
  options = LiveFeedbackOptions();
  options.min_sharpness_history = 20;
  EXPECT_FALSE(options.Check().ok());
  options = LiveFeedbackOptions();
  options.examination.max_roll_deg = 0.0;
  EXPECT_FALSE(options.Check().ok());
}

}  // namespace
}  // namespace viewsphere
