#include "guidance/triage.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace viewsphere {
namespace {

using ::testing::HasSubstr;

struct TriageSetup {
  ObjectFrame frame;  // SfM gauge = object frame
  std::vector<RegisteredShot> shots;
  ReconstructionView view;
  Hint failed;
};

// Shots at 0°, 30°, 60° (distance 5) and 80° (distance 4, the current one);
// the 80° shot sees 5 points, the others 50 each. The failed hint went from
// 80° (anchored at the 60° frontier) toward 90°.
TriageSetup MakeSetup() {
  TriageSetup s;
  s.shots = {{1, {0.0, 20.0, 4.0}}, {2, {30.0, 20.0, 4.0}}, {3, {60.0, 20.0, 5.0}}, {4, {80.0, 20.0, 4.0}}};
  for (const RegisteredShot& shot : s.shots) {
    const int count = shot.image_id == 4 ? 5 : 50;
    for (int i = 0; i < count; ++i) {
      ScenePoint p;
      p.track = {shot.image_id, shot.image_id == 1 ? 2u : 1u};
      p.triangulation_angle_deg = 10.0;
      s.view.points.push_back(p);
    }
  }
  s.failed.kind = HintKind::kHorizontal;
  s.failed.has_target = true;
  s.failed.from_image_id = 4;
  s.failed.from = s.shots[3].pose;
  s.failed.anchor_image_id = 3;
  s.failed.anchor = s.shots[2].pose;
  s.failed.target = {90.0, 20.0, 5.0};
  return s;
}

TriageResult Triage(const TriageSetup& s, const Hint& failed, const MatchStatistics& stats, int failures) {
  return TriageFailure(&s.frame, s.view, s.shots, 3, failed, stats, failures, +1, HintOptions(), TriageOptions());
}

TEST(TriageTest, FarDistanceShortensTheStepPerFailure) {
  const TriageSetup s = MakeSetup();
  const MatchStatistics far{5, 3, 3};
  TriageResult result = Triage(s, s.failed, far, 1);
  EXPECT_EQ(result.reason, FailureReason::kFarDistance);
  EXPECT_EQ(result.hint.kind, HintKind::kReshootCloser);
  EXPECT_NEAR(result.hint.target.azimuth_deg, 75.0, 1e-9);  // halfway from the 60° anchor
  EXPECT_NEAR(result.hint.step_scale, 0.5, 1e-12);
  EXPECT_EQ(result.hint.from_image_id, 4u);
  EXPECT_THAT(result.message, HasSubstr("too far from the existing shots"));
  EXPECT_THAT(result.message, HasSubstr("move left 5°"));  // from the current 80° shot
  // Consecutive failures keep halving, down to the floor.
  result = Triage(s, result.hint, far, 2);
  EXPECT_NEAR(result.hint.target.azimuth_deg, 67.5, 1e-9);
  EXPECT_NEAR(result.hint.step_scale, 0.25, 1e-12);
  result = Triage(s, result.hint, far, 3);
  result = Triage(s, result.hint, far, 4);
  EXPECT_NEAR(result.hint.step_scale, 0.125, 1e-12);
  EXPECT_NEAR(result.hint.target.azimuth_deg, 63.75, 1e-9);
  EXPECT_THAT(result.message, HasSubstr("failure 4 in a row"));
}

TEST(TriageTest, BothConditionsGiveTheFarDistanceHint) {
  const TriageSetup s = MakeSetup();
  const TriageResult result = Triage(s, s.failed, {5, 3, 2}, 1);
  EXPECT_EQ(result.reason, FailureReason::kFarDistance);
  EXPECT_EQ(result.hint.kind, HintKind::kReshootCloser);
}

TEST(TriageTest, LackOfGeometryStepsBackAtTheLocalFarthestDistance) {
  const TriageSetup s = MakeSetup();
  const TriageResult result = Triage(s, s.failed, {100, 3, 5}, 1);
  EXPECT_EQ(result.reason, FailureReason::kLackOfGeometry);
  EXPECT_EQ(result.hint.kind, HintKind::kStepBack);
  // Shots within 45° of the 90° target: 60° (50 points, distance 5) and 80° (5 points).
  EXPECT_EQ(result.sparsest_image_id, 4u);
  EXPECT_NEAR(result.hint.target.azimuth_deg, 80.0, 1e-9);
  EXPECT_NEAR(result.hint.target.distance, 5.0 * 1.3, 1e-9);
  EXPECT_THAT(result.message, HasSubstr("too few reconstructed points"));
  EXPECT_THAT(result.message, HasSubstr("step back"));
}

TEST(TriageTest, MatchedButUnplacedReshootsInPlace) {
  const TriageSetup s = MakeSetup();
  const TriageResult result = Triage(s, s.failed, {100, 3, 100}, 1);
  EXPECT_EQ(result.reason, FailureReason::kUnknown);
  EXPECT_NEAR(result.hint.target.azimuth_deg, 90.0, 1e-9);
  EXPECT_THAT(result.message, HasSubstr("hold the camera still"));
}

TEST(TriageTest, BeforeAnyReconstructionTheStartStepShortens) {
  const HintOptions hint_options;
  const Hint start = StartHint(1, +1, 1.0, hint_options);
  const TriageResult result = TriageFailure(nullptr, ReconstructionView(), {}, -1, start, {4, kInvalidImageId, 0}, 1, +1,
                                            hint_options, TriageOptions());
  EXPECT_EQ(result.reason, FailureReason::kFarDistance);
  EXPECT_EQ(result.hint.kind, HintKind::kStart);
  EXPECT_NEAR(result.hint.azimuth_step_deg, 15.0, 1e-12);
  EXPECT_THAT(result.message, HasSubstr("Move right 15°"));
  TriageOptions bad;
  bad.shorten_factor = 1.5;
  EXPECT_EQ(bad.Check().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
