#include "guidance/examination.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "guidance/test_layouts.h"

namespace viewsphere {
namespace {

using ::testing::HasSubstr;
using testing_layouts::CameraAt;
using testing_layouts::ShotSpec;


// SfM gauge = object frame, radius 1.
ObjectFrame Frame() { return ObjectFrame(); }

CameraPose Shot(const Rigid3d& cam_from_world) { return {7, cam_from_world, true}; }

Hint HintAt(double azimuth_deg, double elevation_deg = 20.0) {
  Hint hint;
  hint.kind = HintKind::kHorizontal;
  hint.has_target = true;
  hint.target = {azimuth_deg, elevation_deg, 4.0};
  return hint;
}

TEST(ExaminationTest, GoodShotIsAccepted) {
  const Hint hint = HintAt(30.0);
  const ExaminationResult result = ExamineShot(Frame(), Shot(CameraAt({35.0, 25.0, 4.0, 3.0})), &hint, ExaminationOptions());
  EXPECT_TRUE(result.accepted);
  EXPECT_TRUE(result.findings.empty());
  EXPECT_NEAR(result.off_axis_deg, 0.0, 1e-6);
  EXPECT_TRUE(result.roll_defined);
  EXPECT_NEAR(std::abs(result.roll_deg), 3.0, 1e-6);
  EXPECT_NEAR(result.azimuth_error_deg, 5.0, 1e-6);
  EXPECT_NEAR(result.pose.elevation_deg, 25.0, 1e-6);
}

TEST(ExaminationTest, FacingAwayIsRejected) {
  // At 30° but aimed at a point behind the camera.
  const Eigen::Vector3d eye = 4.0 * DirectionFromAngles(30.0, 20.0);
  const Rigid3d away = LookAt(eye, 2.0 * eye, Eigen::Vector3d::UnitZ());
  const Hint hint = HintAt(30.0);
  const ExaminationResult result = ExamineShot(Frame(), Shot(away), &hint, ExaminationOptions());
  EXPECT_FALSE(result.accepted);
  ASSERT_TRUE(result.Has(ExaminationFinding::kFacingAway));
  EXPECT_GT(result.off_axis_deg, 170.0);
  EXPECT_THAT(result.findings[0].message, HasSubstr("faced away"));
  // Slightly off-centre framing is fine.
  const Rigid3d off_centre = LookAt(eye, Eigen::Vector3d(0.0, 0.0, 1.0), Eigen::Vector3d::UnitZ());
  EXPECT_TRUE(ExamineShot(Frame(), Shot(off_centre), &hint, ExaminationOptions()).accepted);
}

TEST(ExaminationTest, UpsideDownIsRejectedPortraitIsNot) {
  const Hint hint = HintAt(30.0);
  ExaminationResult result = ExamineShot(Frame(), Shot(CameraAt({30.0, 20.0, 4.0, 180.0})), &hint, ExaminationOptions());
  EXPECT_FALSE(result.accepted);
  EXPECT_TRUE(result.Has(ExaminationFinding::kUpsideDown));
  EXPECT_NEAR(std::abs(result.roll_deg), 180.0, 1e-6);
  EXPECT_THAT(result.findings[0].message, HasSubstr("upside down"));
  result = ExamineShot(Frame(), Shot(CameraAt({30.0, 20.0, 4.0, -90.0})), &hint, ExaminationOptions());
  EXPECT_TRUE(result.accepted);
  EXPECT_NEAR(std::abs(result.roll_deg), 90.0, 1e-6);
  // Straight down the roll is undefined and never rejected.
  const Rigid3d top = LookAt(Eigen::Vector3d(0, 0, 4), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX());
  result = ExamineShot(Frame(), Shot(top), nullptr, ExaminationOptions());
  EXPECT_FALSE(result.roll_defined);
  EXPECT_TRUE(result.accepted);
}

TEST(ExaminationTest, FarFromTheHintedAzimuthIsRejected) {
  const Hint hint = HintAt(30.0);
  ExaminationResult result = ExamineShot(Frame(), Shot(CameraAt({100.0, 20.0, 4.0, 0.0})), &hint, ExaminationOptions());
  EXPECT_FALSE(result.accepted);
  EXPECT_TRUE(result.Has(ExaminationFinding::kOffHint));
  EXPECT_NEAR(result.azimuth_error_deg, 70.0, 1e-6);
  EXPECT_THAT(result.findings[0].message, HasSubstr("70° right of the hinted position"));
  // 50° off: inside the 60° limit.
  EXPECT_TRUE(ExamineShot(Frame(), Shot(CameraAt({80.0, 20.0, 4.0, 0.0})), &hint, ExaminationOptions()).accepted);
  // Wrapping: hint at 170°, shot at -150° is 40° away.
  const Hint wrap = HintAt(170.0);
  EXPECT_TRUE(ExamineShot(Frame(), Shot(CameraAt({-150.0, 20.0, 4.0, 0.0})), &wrap, ExaminationOptions()).accepted);
  // Near the pole azimuth is not examined.
  const Hint high = HintAt(30.0, 80.0);
  EXPECT_TRUE(ExamineShot(Frame(), Shot(CameraAt({150.0, 78.0, 4.0, 0.0})), &high, ExaminationOptions()).accepted);
  // Without a hint target there is nothing to compare with.
  Hint start;
  EXPECT_TRUE(ExamineShot(Frame(), Shot(CameraAt({150.0, 20.0, 4.0, 0.0})), &start, ExaminationOptions()).accepted);
}

TEST(ExaminationTest, MovingBackwardIsNotExamined) {
  const Hint hint = HintAt(30.0);
  EXPECT_TRUE(ExamineShot(Frame(), Shot(CameraAt({30.0, 20.0, 12.0, 0.0})), &hint, ExaminationOptions()).accepted);
  EXPECT_TRUE(ExamineShot(Frame(), Shot(CameraAt({30.0, 20.0, 1.5, 0.0})), &hint, ExaminationOptions()).accepted);
}

TEST(ExaminationTest, NonStrictReportsWithoutRejecting) {
  ExaminationOptions options;
  options.strict = false;
  const Hint hint = HintAt(30.0);
  const ExaminationResult result = ExamineShot(Frame(), Shot(CameraAt({120.0, 20.0, 4.0, 180.0})), &hint, options);
  EXPECT_TRUE(result.accepted);
  EXPECT_TRUE(result.Has(ExaminationFinding::kUpsideDown));
  EXPECT_TRUE(result.Has(ExaminationFinding::kOffHint));
  EXPECT_FALSE(result.Has(ExaminationFinding::kFacingAway));
}

TEST(ExaminationTest, WorksInAnArbitraryGauge) {
  // The same upside-down shot seen through a rotated, scaled frame.
  ObjectFrame frame;
  frame.sfm_from_object = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  frame.center = Eigen::Vector3d(5, -1, 2);
  frame.radius = 0.2;
  const Rigid3d in_object = CameraAt({30.0, 20.0, 4.0, 170.0});
  // cam_from_sfm = cam_from_object * object_from_sfm, with the scale folded into the translation.
  const Eigen::Quaterniond r = in_object.rotation * Eigen::Quaterniond(frame.sfm_from_object).conjugate();
  const Rigid3d cam_from_sfm(r, frame.radius * in_object.translation - r * frame.center);
  const ExaminationResult result = ExamineShot(frame, Shot(cam_from_sfm), nullptr, ExaminationOptions());
  EXPECT_TRUE(result.Has(ExaminationFinding::kUpsideDown));
  EXPECT_NEAR(result.pose.azimuth_deg, 30.0, 1e-6);
  EXPECT_NEAR(result.pose.distance, 4.0, 1e-6);
}

}  // namespace
}  // namespace viewsphere
