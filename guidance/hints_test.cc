#include "guidance/hints.h"

#include <functional>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace viewsphere {
namespace {

using ::testing::HasSubstr;

ObjectFrame UnitFrame() {
  ObjectFrame frame;
  frame.center = Eigen::Vector3d(1.0, 2.0, 3.0);
  frame.radius = 0.5;
  return frame;
}

std::vector<RegisteredShot> Shots(const std::vector<std::pair<double, double>>& azimuth_elevation, double distance = 4.0) {
  std::vector<RegisteredShot> shots;
  for (size_t i = 0; i < azimuth_elevation.size(); ++i)
    shots.push_back({static_cast<image_id_t>(i + 1), {azimuth_elevation[i].first, azimuth_elevation[i].second, distance}});
  return shots;
}

// Faces with certainty from `certainty(face)`, the bottom unreachable, weakest sample at the centre.
std::vector<FaceCertainty> Faces(const Icosahedron& ico, const std::function<double(const IcosahedronFace&)>& certainty) {
  std::vector<FaceCertainty> faces(20);
  for (int f = 0; f < 20; ++f) {
    faces[f].face = f;
    faces[f].reachable = ico.face(f).band != FaceBand::kBottom;
    faces[f].certainty = certainty(ico.face(f));
    faces[f].weakest_direction = ico.face(f).normal;
    faces[f].num_samples = 16;
  }
  return faces;
}

std::vector<std::pair<double, double>> FullRing() {
  std::vector<std::pair<double, double>> ring;
  for (int i = 0; i < 12; ++i) ring.push_back({WrapDegrees(30.0 * i), 20.0});
  return ring;
}

const std::vector<int> kNoAttempts(20, 0);

TEST(HintsTest, StartHints) {
  const HintOptions options;
  const Hint first = StartHint(0, 0, 1.0, options);
  EXPECT_EQ(first.kind, HintKind::kStart);
  EXPECT_FALSE(first.has_target);
  EXPECT_THAT(first.message, HasSubstr("first shot"));
  const Hint second = StartHint(1, 0, 1.0, options);
  EXPECT_DOUBLE_EQ(second.azimuth_step_deg, 30.0);
  EXPECT_THAT(second.message, HasSubstr("Move right 30°"));
  const Hint left_half = StartHint(1, -1, 0.5, options);
  EXPECT_DOUBLE_EQ(left_half.azimuth_step_deg, -15.0);
  EXPECT_THAT(left_half.message, HasSubstr("Move left 15°"));
}

TEST(HintsTest, HorizontalStepsAroundAtRingElevationAndDistance) {
  const Icosahedron ico;
  const ObjectFrame frame = UnitFrame();
  const auto shots = Shots({{0.0, 20.0}, {30.0, 22.0}, {60.0, 18.0}});
  const auto faces = Faces(ico, [](const IcosahedronFace&) { return 0.0; });
  const Hint hint = ComputeNextHint(frame, shots, 2, faces, kNoAttempts, ico, +1, HintOptions());
  EXPECT_EQ(hint.kind, HintKind::kHorizontal);
  EXPECT_EQ(hint.from_image_id, 3u);
  EXPECT_EQ(hint.anchor_image_id, 3u);
  EXPECT_NEAR(hint.target.azimuth_deg, 90.0, 1e-9);
  EXPECT_NEAR(hint.target.elevation_deg, 20.0, 1e-9);  // ring median
  EXPECT_NEAR(hint.target.distance, 4.0, 1e-9);
  EXPECT_NEAR(hint.target_distance_sfm, 2.0, 1e-9);
  EXPECT_NEAR((hint.target_center_sfm - frame.ToSfm(PositionFromSpherical(hint.target))).norm(), 0.0, 1e-12);
  EXPECT_NEAR((hint.look_at_sfm - frame.center).norm(), 0.0, 1e-12);
  EXPECT_NEAR((hint.arrow - (PositionFromSpherical(hint.target) - PositionFromSpherical(shots[2].pose))).norm(), 0.0, 1e-12);
  EXPECT_NEAR(hint.azimuth_step_deg, 30.0, 1e-9);
  EXPECT_THAT(hint.message, HasSubstr("move right 30° around the object"));

  const auto left = Shots({{0.0, 20.0}, {-30.0, 20.0}, {-60.0, 20.0}});
  const Hint left_hint = ComputeNextHint(frame, left, 2, faces, kNoAttempts, ico, -1, HintOptions());
  EXPECT_NEAR(left_hint.target.azimuth_deg, -90.0, 1e-9);
  EXPECT_THAT(left_hint.message, HasSubstr("move left 30°"));
}

TEST(HintsTest, HorizontalContinuesFromTheRingFrontier) {
  const Icosahedron ico;
  const auto faces = Faces(ico, [](const IcosahedronFace&) { return 0.0; });
  // The person is back at 30° but 60° and 90° are already shot: continue from 90°.
  const auto shots = Shots({{0.0, 20.0}, {60.0, 20.0}, {90.0, 20.0}, {30.0, 20.0}});
  Hint hint = ComputeNextHint(UnitFrame(), shots, 3, faces, kNoAttempts, ico, +1, HintOptions());
  EXPECT_EQ(hint.anchor_image_id, 3u);
  EXPECT_NEAR(hint.target.azimuth_deg, 120.0, 1e-9);
  EXPECT_THAT(hint.message, HasSubstr("move right 90°"));
  // A gap wider than 45° stops the walk: fill it first.
  const auto gap = Shots({{0.0, 20.0}, {30.0, 20.0}, {120.0, 20.0}});
  hint = ComputeNextHint(UnitFrame(), gap, 1, faces, kNoAttempts, ico, +1, HintOptions());
  EXPECT_NEAR(hint.target.azimuth_deg, 60.0, 1e-9);
}

TEST(HintsTest, RingCoverage) {
  HintOptions options;
  RingCoverage ring = ComputeRingCoverage(Shots(FullRing()), 11, +1, options);
  EXPECT_TRUE(ring.complete);
  EXPECT_NEAR(ring.max_gap_deg, 30.0, 1e-9);
  EXPECT_EQ(ring.num_ring_shots, 12);
  auto missing = FullRing();
  missing.erase(missing.begin() + 5, missing.begin() + 7);  // 150° and 180° missing
  ring = ComputeRingCoverage(Shots(missing), 0, +1, options);
  EXPECT_FALSE(ring.complete);
  EXPECT_NEAR(ring.max_gap_deg, 90.0, 1e-9);
  EXPECT_EQ(ring.frontier, 4);  // the 120° shot
  // High shots are not ring shots.
  auto high = FullRing();
  for (auto& shot : high) shot.second = 70.0;
  EXPECT_EQ(ComputeRingCoverage(Shots(high), 0, +1, options).num_ring_shots, 0);
  EXPECT_FALSE(ComputeRingCoverage(Shots(high), 0, +1, options).complete);
}

TEST(HintsTest, ReplenishGoesToTheLeastCertainFaceOneStepAtATime) {
  const Icosahedron ico;
  const HintOptions options;
  const auto shots = Shots(FullRing());
  auto faces = Faces(ico, [](const IcosahedronFace& f) { return f.band == FaceBand::kTop ? 0.2 : 0.9; });
  // Equal certainty: the top face nearest the current shot (330°) wins.
  Hint hint = ComputeNextHint(UnitFrame(), shots, 11, faces, kNoAttempts, ico, +1, options);
  EXPECT_EQ(hint.kind, HintKind::kReplenish);
  EXPECT_EQ(hint.target_face, 4);
  EXPECT_NEAR(ico.face(4).azimuth_deg, -36.0, 1e-9);
  // The face centre (52.6°) is more than 30° from every ring shot: a waypoint 30° up from the nearest one.
  EXPECT_TRUE(hint.intermediate);
  const Eigen::Vector3d anchor = PositionFromSpherical(hint.anchor).normalized();
  EXPECT_NEAR(AngleBetweenDeg(anchor, PositionFromSpherical(hint.target)), options.max_step_deg, 1e-6);
  EXPECT_GT(hint.target.elevation_deg, 40.0);
  EXPECT_THAT(hint.message, HasSubstr("raise the camera"));
  EXPECT_THAT(hint.message, HasSubstr("top face 4"));

  // A much less certain face wins over a short walk.
  faces[1].certainty = 0.0;
  hint = ComputeNextHint(UnitFrame(), shots, 11, faces, kNoAttempts, ico, +1, options);
  EXPECT_EQ(hint.target_face, 1);

  // With a shot near the face, the target is the face's weakest sample itself.
  auto with_high = FullRing();
  with_high.push_back({110.0, 45.0});
  hint = ComputeNextHint(UnitFrame(), Shots(with_high), 12, faces, kNoAttempts, ico, +1, options);
  EXPECT_EQ(hint.target_face, 1);
  EXPECT_FALSE(hint.intermediate);
  EXPECT_NEAR(hint.target.azimuth_deg, ico.face(1).azimuth_deg, 1e-9);
  EXPECT_NEAR(hint.target.elevation_deg, ico.face(1).elevation_deg, 1e-9);
  EXPECT_EQ(hint.anchor_image_id, 13u);
}

TEST(HintsTest, ReplenishElevationIsClamped) {
  const Icosahedron ico;
  auto faces = Faces(ico, [](const IcosahedronFace& f) { return f.band == FaceBand::kTop ? 0.2 : 0.9; });
  for (auto& face : faces) face.weakest_direction = DirectionFromAngles(ico.face(face.face).azimuth_deg, 89.0);
  auto shots = FullRing();
  for (int i = 0; i < 5; ++i) shots.push_back({36.0 + 72.0 * i, 60.0});
  const Hint hint = ComputeNextHint(UnitFrame(), Shots(shots), 16, faces, kNoAttempts, ico, +1, HintOptions());
  EXPECT_EQ(hint.kind, HintKind::kReplenish);
  EXPECT_NEAR(hint.target.elevation_deg, 75.0, 1e-6);
}

TEST(HintsTest, CompleteWhenEveryReachableFaceIsCovered) {
  const Icosahedron ico;
  const auto faces = Faces(ico, [](const IcosahedronFace& f) { return f.band == FaceBand::kBottom ? 0.0 : 0.7; });
  const Hint hint = ComputeNextHint(UnitFrame(), Shots(FullRing()), 11, faces, kNoAttempts, ico, +1, HintOptions());
  EXPECT_EQ(hint.kind, HintKind::kComplete);
  EXPECT_FALSE(hint.has_target);
  EXPECT_THAT(hint.message, HasSubstr("Complete: all 15 reachable faces"));
  EXPECT_THAT(hint.message, HasSubstr("The 5 bottom faces cannot be seen with the object on a table"));
  const CompletenessVerdict verdict = JudgeCompleteness(faces, kNoAttempts, ico, HintOptions());
  EXPECT_TRUE(verdict.complete);
  EXPECT_EQ(verdict.unreachable_faces, (std::vector<int>{15, 16, 17, 18, 19}));
}

TEST(HintsTest, FacesThatStayUncoveredAreGivenUp) {
  const Icosahedron ico;
  auto faces = Faces(ico, [](const IcosahedronFace& f) { return f.band == FaceBand::kBottom ? 0.0 : 0.7; });
  faces[2].certainty = 0.3;
  std::vector<int> attempts(20, 0);
  CompletenessVerdict verdict = JudgeCompleteness(faces, attempts, ico, HintOptions());
  EXPECT_FALSE(verdict.complete);
  EXPECT_FALSE(verdict.finished);
  EXPECT_EQ(verdict.missing_faces, std::vector<int>{2});
  EXPECT_THAT(verdict.message, HasSubstr("Not complete"));
  attempts[2] = HintOptions().max_attempts_per_face;
  verdict = JudgeCompleteness(faces, attempts, ico, HintOptions());
  EXPECT_FALSE(verdict.complete);
  EXPECT_TRUE(verdict.finished);
  EXPECT_EQ(verdict.given_up_faces, std::vector<int>{2});
  const Hint hint = ComputeNextHint(UnitFrame(), Shots(FullRing()), 11, faces, attempts, ico, +1, HintOptions());
  EXPECT_EQ(hint.kind, HintKind::kComplete);
  EXPECT_THAT(hint.message, HasSubstr("Finished with gaps"));
}

TEST(HintsTest, DescribeMoveWords) {
  const HintOptions options;
  EXPECT_EQ(DescribeMove({0, 20, 4}, {30, 20, 4}, options), "move right 30° around the object, aiming at the object");
  EXPECT_EQ(DescribeMove({0, 20, 4}, {-15, 40, 4}, options),
            "move left 15° around the object, raise the camera 20°, aiming at the object");
  EXPECT_EQ(DescribeMove({170, 40, 4}, {-170, 20, 6}, options),
            "move right 20° around the object, lower the camera 20°, step back, aiming at the object");
  EXPECT_EQ(DescribeMove({0, 20, 4}, {2, 22, 3}, options), "step closer, aiming at the object");
  EXPECT_THAT(DescribeMove({0, 20, 4}, {1, 21, 4}, options), HasSubstr("stay where you are"));
  HintOptions bad;
  bad.azimuth_step_deg = 50.0;  // wider than the ring gap
  EXPECT_EQ(bad.Check().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
