#include "guidance/guidance.h"

#include <cstdio>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "guidance/test_layouts.h"

namespace viewsphere {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;
using testing_layouts::CameraAt;
using testing_layouts::CylinderPoints;
using testing_layouts::MakeView;
using testing_layouts::RandomSimilarity;
using testing_layouts::ShotSpec;
using testing_layouts::Similarity;

Eigen::Vector3d ToObject(const Similarity& gauge, const Eigen::Vector3d& x_gauge) {
  return gauge.rotation.conjugate() * (x_gauge - gauge.translation) / gauge.scale;
}

struct Session {
  Similarity gauge;
  std::vector<testing_layouts::SurfacePoint> points;
  std::vector<Rigid3d> cameras;  // object frame
  ReconstructionView View() const { return MakeView(cameras, points, gauge); }
};

Session MakeSession(uint64_t seed, std::vector<ShotSpec> shots) {
  std::mt19937_64 rng(seed);
  Session session;
  session.gauge = RandomSimilarity(&rng);
  session.points = CylinderPoints(3000, &rng);
  for (const ShotSpec& s : shots) session.cameras.push_back(CameraAt(s));
  return session;
}

// The session's view with its last camera renamed `id` (failed shots leave gaps in the ids).
ReconstructionView ViewWithLastId(const Session& session, image_id_t id) {
  ReconstructionView view = session.View();
  const image_id_t old_id = view.cameras.back().image_id;
  view.cameras.back().image_id = id;
  for (ScenePoint& p : view.points)
    for (image_id_t& track_id : p.track)
      if (track_id == old_id) track_id = id;
  return view;
}

TEST(GuidanceTest, StartsWithStartHints) {
  GuidanceState state;
  const GuidanceOptions options;
  GuidanceReport report = Analyze(ReconstructionView(), options, &state);
  EXPECT_FALSE(report.has_frame);
  EXPECT_EQ(report.frame_status.code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(report.hint.kind, HintKind::kStart);
  EXPECT_THAT(report.hint.message, HasSubstr("first shot"));
  NoteShotTaken(1, report.hint, &state);
  report = Analyze(ReconstructionView(), options, &state);
  EXPECT_THAT(report.hint.message, HasSubstr("Move right 30°"));
}

TEST(GuidanceTest, TravelDirectionFollowsTheSecondShot) {
  const Session session = MakeSession(31, {{0, 20, 4, 0}, {-30, 20, 4, 0}});
  GuidanceState state;
  const GuidanceReport report = Analyze(session.View(), GuidanceOptions(), &state);
  ASSERT_TRUE(report.has_frame);
  EXPECT_EQ(state.travel_direction, -1);
  EXPECT_EQ(report.hint.kind, HintKind::kHorizontal);
  // Two shots only see one side: the centre leans toward them and azimuths stretch a little.
  EXPECT_NEAR(report.hint.target.azimuth_deg, -60.0, 6.0);
  EXPECT_THAT(report.hint.message, HasSubstr("move left 30°"));
}

TEST(GuidanceTest, FailureThenRegistrationAndRejection) {
  Session session = MakeSession(32, {{0, 20, 4, 0}, {30, 20, 4, 0}, {60, 20, 4, 0}});
  const GuidanceOptions options;
  GuidanceState state;
  GuidanceReport report = Analyze(session.View(), options, &state);
  ASSERT_EQ(report.hint.kind, HintKind::kHorizontal);
  const Hint hint = report.hint;
  // Shot 4 fails far from everything.
  NoteShotTaken(4, hint, &state);
  const TriageResult triage = OnShotFailed(session.View(), report, 4, {3, 3, 0}, options, &state);
  EXPECT_EQ(triage.reason, FailureReason::kFarDistance);
  EXPECT_EQ(state.consecutive_failures, 1);
  report = Analyze(session.View(), options, &state);
  EXPECT_EQ(report.hint.kind, HintKind::kReshootCloser);
  EXPECT_NEAR(WrapDegrees(report.hint.target.azimuth_deg - hint.target.azimuth_deg), -15.0, 1e-6);
  // Pair selection for the next shot uses the failed shot's expected azimuth (90°).
  NoteShotTaken(5, report.hint, &state);
  GuidanceOptions narrow = options;
  narrow.pairs.previous_shots = 0;
  narrow.pairs.max_azimuth_difference_deg = 40.0;
  auto pairs = SelectPairsForShot(5, {1, 2, 3, 4}, report, state, narrow);
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0], std::make_pair(image_id_t{5}, image_id_t{3}));
  EXPECT_EQ(pairs[1], std::make_pair(image_id_t{5}, image_id_t{4}));
  // Shot 5 registers upside down: rejected, the same hint again.
  session.cameras.push_back(CameraAt({75, 20, 4, 180}));
  const ExaminationResult rejected = OnShotRegistered(ViewWithLastId(session, 5), 5, options, &state);
  EXPECT_FALSE(rejected.accepted);
  ASSERT_TRUE(state.pending_hint.has_value());
  EXPECT_THAT(state.pending_hint->message, StartsWith("Shot rejected: the camera was held upside down"));
  session.cameras.pop_back();
  // Taken again for that hint and upside down again: the reason is said once, not stacked.
  NoteShotTaken(6, *state.pending_hint, &state);
  session.cameras.push_back(CameraAt({75, 20, 4, 180}));
  EXPECT_FALSE(OnShotRegistered(ViewWithLastId(session, 6), 6, options, &state).accepted);
  session.cameras.pop_back();
  ASSERT_TRUE(state.pending_hint.has_value());
  const std::string& again = state.pending_hint->message;
  EXPECT_THAT(again, StartsWith("Shot rejected: the camera was held upside down"));
  EXPECT_EQ(again.find("Shot rejected", 1), std::string::npos) << again;
  // Shot 6 registers upright: accepted, failures reset.
  NoteShotTaken(6, *state.pending_hint, &state);
  session.cameras.push_back(CameraAt({75, 20, 4, 0}));
  const ExaminationResult accepted = OnShotRegistered(ViewWithLastId(session, 6), 6, options, &state);
  EXPECT_TRUE(accepted.accepted) << (accepted.findings.empty() ? "" : accepted.findings[0].message);
  EXPECT_EQ(state.consecutive_failures, 0);
  EXPECT_FALSE(state.pending_hint.has_value());
}

TEST(GuidanceTest, FollowingTheHintsCompletesTheViewSphere) {
  // A person who follows every hint exactly, in an arbitrary gauge.
  Session session = MakeSession(33, {{0, 20, 4, 0}, {30, 20, 4, 0}});
  const GuidanceOptions options;
  GuidanceState state;
  std::vector<HintKind> kinds;
  bool complete = false;
  for (int shot = 0; shot < 40 && !complete; ++shot) {
    const GuidanceReport report = Analyze(session.View(), options, &state);
    kinds.push_back(report.hint.kind);
    if (report.hint.kind == HintKind::kComplete) {
      complete = report.verdict.complete;
      break;
    }
    ASSERT_TRUE(report.hint.has_target);
    const Eigen::Vector3d eye = ToObject(session.gauge, report.hint.target_center_sfm);
    const Eigen::Vector3d aim = ToObject(session.gauge, report.hint.look_at_sfm);
    session.cameras.push_back(LookAt(eye, aim, Eigen::Vector3d::UnitZ()));
    const image_id_t id = static_cast<image_id_t>(session.cameras.size());
    NoteShotTaken(id, report.hint, &state);
    EXPECT_TRUE(OnShotRegistered(session.View(), id, options, &state).accepted);
  }
  EXPECT_TRUE(complete);
  EXPECT_LE(session.cameras.size(), 30u);
  std::string sequence;
  for (HintKind kind : kinds) sequence += std::string(HintKindName(kind)) + " ";
  std::printf("%zu shots: %s\n", session.cameras.size(), sequence.c_str());
  // Horizontal hints first, then replenish hints, then the verdict.
  ASSERT_GE(kinds.size(), 12u);
  EXPECT_EQ(kinds.front(), HintKind::kHorizontal);
  EXPECT_EQ(kinds.back(), HintKind::kComplete);
  const auto first_replenish = std::find(kinds.begin(), kinds.end(), HintKind::kReplenish);
  ASSERT_NE(first_replenish, kinds.end());
  EXPECT_GE(first_replenish - kinds.begin(), 9);
  EXPECT_TRUE(std::all_of(kinds.begin(), first_replenish, [](HintKind k) { return k == HintKind::kHorizontal; }));
}

TEST(GuidanceTest, OptionsCheckKeepsStepsInsideTheMatchingWindow) {
  GuidanceOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.pairs.max_azimuth_difference_deg = 25.0;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
