#include "guidance/auto_shoot.h"

#include <gtest/gtest.h>

namespace viewsphere {
namespace {

// The object frame is the SfM gauge (centre 0, radius 1); the hint stands at
// azimuth 30°, elevation 20°, 3 radii.
class AutoShootTest : public ::testing::Test {
 protected:
  AutoShootTest() {
    hint_.kind = HintKind::kHorizontal;
    hint_.has_target = true;
    hint_.target = {30.0, 20.0, 3.0};
  }
  // A localized live pose whose camera stands at `at`, looking at the centre.
  static LivePose PoseAt(const SphericalPose& at, bool would_register = true) {
    LivePose pose;
    pose.localized = true;
    pose.would_register = would_register;
    pose.cam_from_world = LookAt(PositionFromSpherical(at), Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    pose.message = would_register ? "a shot now would register" : "too few model points in view";
    return pose;
  }
  ObjectFrame frame_;
  Hint hint_;
  AutoShootOptions options_;
};

TEST_F(AutoShootTest, ShootsAtTheHintWithinTheTolerances) {
  for (const SphericalPose at : {SphericalPose{30, 20, 3}, SphericalPose{39, 20, 3}, SphericalPose{21, 11, 3.5},
                                 SphericalPose{30, 29, 2.45}}) {
    const LivePose pose = PoseAt(at);
    const AutoShootDecision decision = DecideAutoShoot(&pose, &frame_, hint_, options_);
    EXPECT_TRUE(decision.shoot) << at.azimuth_deg << " " << at.elevation_deg << " " << at.distance << ": "
                                << decision.reason;
    EXPECT_NE(decision.reason.find("at the hint"), std::string::npos) << decision.reason;
  }
}

TEST_F(AutoShootTest, WaitsAwayFromTheHint) {
  for (const SphericalPose at : {SphericalPose{42, 20, 3}, SphericalPose{18, 20, 3}, SphericalPose{30, 32, 3},
                                 SphericalPose{30, 8, 3}, SphericalPose{30, 20, 3.7}, SphericalPose{30, 20, 2.3},
                                 SphericalPose{-150, 20, 3}}) {
    const LivePose pose = PoseAt(at);
    const AutoShootDecision decision = DecideAutoShoot(&pose, &frame_, hint_, options_);
    EXPECT_FALSE(decision.shoot) << at.azimuth_deg << " " << at.elevation_deg << " " << at.distance;
    EXPECT_NE(decision.reason.find("not at the hint yet"), std::string::npos) << decision.reason;
  }
  // The reason gives the remaining move, signed: 12° of azimuth left to go.
  const LivePose short_of_it = PoseAt({18, 20, 3});
  EXPECT_NE(DecideAutoShoot(&short_of_it, &frame_, hint_, options_).reason.find("12° azimuth"), std::string::npos);
}

TEST_F(AutoShootTest, AzimuthWrapsAroundTheBackOfTheObject) {
  hint_.target = {176.0, 20.0, 3.0};
  const LivePose across = PoseAt({-176.0, 20.0, 3.0});  // 8° away across ±180°
  EXPECT_TRUE(DecideAutoShoot(&across, &frame_, hint_, options_).shoot);
  const LivePose far = PoseAt({-160.0, 20.0, 3.0});  // 24° away
  EXPECT_FALSE(DecideAutoShoot(&far, &frame_, hint_, options_).shoot);
}

TEST_F(AutoShootTest, NeverShootsWhereTheShotWouldNotRegisterOrWithoutAPose) {
  const LivePose unregistrable = PoseAt({30, 20, 3}, /*would_register=*/false);
  AutoShootDecision decision = DecideAutoShoot(&unregistrable, &frame_, hint_, options_);
  EXPECT_FALSE(decision.shoot);
  EXPECT_NE(decision.reason.find("would not register: too few model points"), std::string::npos) << decision.reason;

  LivePose lost = PoseAt({30, 20, 3});
  lost.localized = false;
  lost.message = "no model points matched";
  decision = DecideAutoShoot(&lost, &frame_, hint_, options_);
  EXPECT_FALSE(decision.shoot);
  EXPECT_NE(decision.reason.find("not localized: no model points matched"), std::string::npos) << decision.reason;

  EXPECT_FALSE(DecideAutoShoot(nullptr, &frame_, hint_, options_).shoot);
  const LivePose pose = PoseAt({30, 20, 3});
  EXPECT_FALSE(DecideAutoShoot(&pose, nullptr, hint_, options_).shoot);
}

TEST_F(AutoShootTest, AHintWithoutTargetTakesAnyRegistrablePlace) {
  hint_.has_target = false;
  const LivePose pose = PoseAt({-120, 50, 6});
  EXPECT_TRUE(DecideAutoShoot(&pose, &frame_, hint_, options_).shoot);
}

TEST_F(AutoShootTest, TighterTolerancesAndTheirChecks) {
  options_.tolerance_deg = 5.0;
  const LivePose pose = PoseAt({37, 20, 3});
  EXPECT_FALSE(DecideAutoShoot(&pose, &frame_, hint_, options_).shoot);
  EXPECT_TRUE(options_.Check().ok());
  options_.tolerance_deg = 0.0;
  EXPECT_FALSE(options_.Check().ok());
  options_.tolerance_deg = 10.0;
  options_.tolerance_distance = 1.5;
  EXPECT_FALSE(options_.Check().ok());
}

}  // namespace
}  // namespace viewsphere
