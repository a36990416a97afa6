#include "guidance/object_frame.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "guidance/test_layouts.h"

namespace viewsphere {
namespace {

using testing_layouts::CameraAt;
using testing_layouts::CylinderPoints;
using testing_layouts::MakeView;
using testing_layouts::NoisyCameraAt;
using testing_layouts::RandomSimilarity;
using testing_layouts::Ring;
using testing_layouts::ShotSpec;
using testing_layouts::Similarity;
using testing_layouts::TablePoints;

struct Layout {
  std::vector<Rigid3d> cameras;
  std::vector<testing_layouts::SurfacePoint> points;
};

Layout NoisyLayout(const std::vector<ShotSpec>& shots, std::mt19937_64* rng, bool table = true) {
  Layout layout;
  for (const ShotSpec& shot : shots) layout.cameras.push_back(NoisyCameraAt(shot, 0.05, 2.0, rng));
  layout.points = CylinderPoints(1500, rng);
  if (table) {
    auto table_points = TablePoints(500, 3.0, rng);
    layout.points.insert(layout.points.end(), table_points.begin(), table_points.end());
  }
  return layout;
}

// Centre within `center_tol` radii, up within `up_tol_deg`, radius within a factor 1.6 of the truth (~1.2).
void ExpectRecovers(const ObjectFrame& frame, const Similarity& gauge, double center_tol, double up_tol_deg) {
  const double center_error = (frame.center - gauge.Apply(Eigen::Vector3d::Zero())).norm() / gauge.scale;
  EXPECT_LT(center_error, center_tol);
  EXPECT_LT(AngleBetweenDeg(frame.Axis(2), gauge.ApplyDirection(Eigen::Vector3d::UnitZ())), up_tol_deg);
  EXPECT_GT(frame.radius / gauge.scale, 1.2 / 1.6);
  EXPECT_LT(frame.radius / gauge.scale, 1.2 * 1.6);
  // The axes are orthonormal and right-handed.
  EXPECT_NEAR((frame.sfm_from_object.transpose() * frame.sfm_from_object - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-9);
  EXPECT_NEAR(frame.sfm_from_object.determinant(), 1.0, 1e-9);
}

TEST(ObjectFrameTest, FullRingRecoversCenterUpAndSphericalPoses) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    std::mt19937_64 rng(seed);
    const Similarity gauge = RandomSimilarity(&rng);
    const std::vector<ShotSpec> shots = Ring(12, 30.0, 20.0, 4.0, 10.0);
    const Layout layout = NoisyLayout(shots, &rng);
    const ReconstructionView view = MakeView(layout.cameras, layout.points, gauge);
    StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, ObjectFrameOptions());
    ASSERT_TRUE(frame.ok()) << frame.status().ToString();
    EXPECT_EQ(frame->up_source, UpSource::kRegressionPlane);
    EXPECT_EQ(frame->reference_image_id, 1u);
    ExpectRecovers(*frame, gauge, 0.25, 3.0);
    for (size_t i = 0; i < shots.size(); ++i) {
      const SphericalPose pose = frame->CameraSpherical(view.cameras[i].cam_from_world);
      // The first shot defines azimuth 0; the ring walks counter-clockwise.
      EXPECT_NEAR(WrapDegrees(pose.azimuth_deg - (shots[i].azimuth_deg - shots[0].azimuth_deg)), 0.0, 4.0) << i;
      EXPECT_NEAR(pose.elevation_deg, 20.0, 4.0) << i;
      EXPECT_NEAR(pose.distance * frame->radius / gauge.scale, 4.0, 0.4) << i;
    }
  }
}

// A session shot in portrait or with the camera on its side gives the frame of
// one shot upright: z is the ring's axis, not the cameras' mean image-up.
TEST(ObjectFrameTest, RolledCamerasGiveTheFrameOfUprightOnes) {
  for (double roll : {90.0, -90.0, 35.0}) {
    for (uint64_t seed = 21; seed <= 23; ++seed) {
      std::mt19937_64 rng(seed);
      const Similarity gauge = RandomSimilarity(&rng);
      std::vector<ShotSpec> shots = Ring(16, 22.5, 20.0, 4.0, 5.0);
      std::vector<ShotSpec> rolled = shots;
      for (ShotSpec& shot : rolled) shot.roll_deg = roll;
      std::mt19937_64 rng_upright(seed * 100), rng_rolled(seed * 100);
      const Layout upright_layout = NoisyLayout(shots, &rng_upright);
      const Layout rolled_layout = NoisyLayout(rolled, &rng_rolled);
      const ReconstructionView upright_view = MakeView(upright_layout.cameras, upright_layout.points, gauge);
      const ReconstructionView rolled_view = MakeView(rolled_layout.cameras, rolled_layout.points, gauge);
      StatusOr<ObjectFrame> upright = EstimateObjectFrame(upright_view, ObjectFrameOptions());
      StatusOr<ObjectFrame> frame = EstimateObjectFrame(rolled_view, ObjectFrameOptions());
      ASSERT_TRUE(upright.ok() && frame.ok());
      EXPECT_EQ(frame->up_source, UpSource::kRegressionPlane) << "roll " << roll << " seed " << seed;
      const Eigen::Vector3d truth = gauge.ApplyDirection(Eigen::Vector3d::UnitZ());
      EXPECT_LT(AngleBetweenDeg(frame->Axis(2), truth), 2.0) << "roll " << roll << " seed " << seed;
      EXPECT_LT(AngleBetweenDeg(frame->Axis(2), upright->Axis(2)), 1.0) << "roll " << roll << " seed " << seed;
      EXPECT_NEAR(frame->CameraSpherical(rolled_view.cameras[3].cam_from_world).elevation_deg, 20.0, 4.0);
    }
  }
}

// Seed 002's rule on a partly walked ring: 120° of arc (7 shots 20° apart,
// handheld noise) spans a well-conditioned plane, so z is its normal whatever
// the rolls: upright, portrait both ways, on its side at 35°. The full ring
// of the same shots is the reference.
TEST(ObjectFrameTest, PartialRingInPortraitGivesTheRingAxis) {
  for (int count : {7, 18}) {
    for (double roll : {0.0, 90.0, -90.0, 35.0}) {
      for (uint64_t seed = 31; seed <= 34; ++seed) {
        std::mt19937_64 rng(seed);
        const Similarity gauge = RandomSimilarity(&rng);
        std::vector<ShotSpec> shots = Ring(count, 20.0, 20.0, 4.0, 10.0);
        std::vector<ShotSpec> rolled = shots;
        for (ShotSpec& shot : rolled) shot.roll_deg = roll;
        std::mt19937_64 rng_upright(seed * 100), rng_rolled(seed * 100);
        const Layout upright_layout = NoisyLayout(shots, &rng_upright);
        const Layout rolled_layout = NoisyLayout(rolled, &rng_rolled);
        const ReconstructionView upright_view = MakeView(upright_layout.cameras, upright_layout.points, gauge);
        const ReconstructionView rolled_view = MakeView(rolled_layout.cameras, rolled_layout.points, gauge);
        StatusOr<ObjectFrame> upright = EstimateObjectFrame(upright_view, ObjectFrameOptions());
        StatusOr<ObjectFrame> frame = EstimateObjectFrame(rolled_view, ObjectFrameOptions());
        ASSERT_TRUE(upright.ok() && frame.ok());
        const std::string where = "shots " + std::to_string(count) + " roll " + std::to_string(roll) + " seed " +
                                  std::to_string(seed) + " conditioning " + std::to_string(frame->plane_conditioning) + " width " + std::to_string(frame->plane_width);
        EXPECT_EQ(frame->up_source, UpSource::kRegressionPlane) << where;
        EXPECT_GE(frame->plane_conditioning, ObjectFrameOptions().min_plane_conditioning) << where;
        const Eigen::Vector3d truth = gauge.ApplyDirection(Eigen::Vector3d::UnitZ());
        EXPECT_LT(AngleBetweenDeg(frame->Axis(2), truth), 2.0) << where;
        EXPECT_LT(AngleBetweenDeg(frame->Axis(2), upright->Axis(2)), 1e-9) << where;
        EXPECT_NEAR(frame->CameraSpherical(rolled_view.cameras[3].cam_from_world).elevation_deg, 20.0, 4.0) << where;
      }
    }
  }
}

// A short arc is an ill-conditioned plane: the horizon of each camera's
// horizontal image axis (the one along the walk) stands in, for portrait
// shots as for landscape ones.
TEST(ObjectFrameTest, ShortPortraitArcFallsBackToTheSameHorizon) {
  for (double roll : {90.0, -90.0}) {
    for (uint64_t seed = 11; seed <= 14; ++seed) {
      std::mt19937_64 rng(seed);
      const Similarity gauge = RandomSimilarity(&rng);
      std::vector<ShotSpec> shots = Ring(5, 15.0, 25.0);  // 60° of arc, as PartialRingFallsBackToCameraHorizon
      std::vector<ShotSpec> rolled = shots;
      for (ShotSpec& shot : rolled) shot.roll_deg = roll;
      // The noise of PartialRingFallsBackToCameraHorizon, for both.
      std::mt19937_64 rng_rolled = rng;
      const Layout upright_layout = NoisyLayout(shots, &rng);
      const Layout rolled_layout = NoisyLayout(rolled, &rng_rolled);
      StatusOr<ObjectFrame> upright =
          EstimateObjectFrame(MakeView(upright_layout.cameras, upright_layout.points, gauge), ObjectFrameOptions());
      StatusOr<ObjectFrame> frame =
          EstimateObjectFrame(MakeView(rolled_layout.cameras, rolled_layout.points, gauge), ObjectFrameOptions());
      ASSERT_TRUE(upright.ok() && frame.ok());
      const std::string where = "roll " + std::to_string(roll) + " seed " + std::to_string(seed) + " conditioning " +
                                std::to_string(frame->plane_conditioning) + " width " + std::to_string(frame->plane_width);
      EXPECT_EQ(upright->up_source, UpSource::kCameraHorizon) << where;
      EXPECT_EQ(frame->up_source, UpSource::kCameraHorizon) << where;
      ExpectRecovers(*frame, gauge, 0.5, 6.0);
      // The horizontals are the upright x-axes rotated by the roll about each optical axis: the same lines.
      EXPECT_LT(AngleBetweenDeg(frame->Axis(2), upright->Axis(2)), 3.0) << where;
    }
  }
}

TEST(ObjectFrameTest, TiltedGaugeIsRecoveredNotAssumed) {
  // The object frame is tilted 20° against the gauge: the gauge's z is not up.
  std::mt19937_64 rng(7);
  Similarity gauge;
  gauge.scale = 0.37;
  gauge.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(20.0 * 3.14159265358979323846 / 180.0, Eigen::Vector3d::UnitX()));
  gauge.translation = Eigen::Vector3d(1.0, -2.0, 0.5);
  std::vector<ShotSpec> shots = Ring(10, 36.0, 25.0);
  for (const ShotSpec& top : Ring(3, 120.0, 60.0, 4.0, 15.0)) shots.push_back(top);
  const Layout layout = NoisyLayout(shots, &rng);
  const ReconstructionView view = MakeView(layout.cameras, layout.points, gauge);
  StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, ObjectFrameOptions());
  ASSERT_TRUE(frame.ok());
  ExpectRecovers(*frame, gauge, 0.25, 3.0);
  EXPECT_NEAR(AngleBetweenDeg(frame->Axis(2), Eigen::Vector3d::UnitZ()), 20.0, 3.0);
}

TEST(ObjectFrameTest, PartialRingFallsBackToCameraHorizon) {
  for (uint64_t seed = 11; seed <= 14; ++seed) {
    std::mt19937_64 rng(seed);
    const Similarity gauge = RandomSimilarity(&rng);
    // Five shots spanning 60° of azimuth, pitched down 25°: the regression
    // plane is ill-conditioned and the mean up leans toward the object.
    const Layout layout = NoisyLayout(Ring(5, 15.0, 25.0), &rng);
    const ReconstructionView view = MakeView(layout.cameras, layout.points, gauge);
    StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, ObjectFrameOptions());
    ASSERT_TRUE(frame.ok());
    EXPECT_EQ(frame->up_source, UpSource::kCameraHorizon);
    // Only the near side is triangulated, so the centre of mass leans toward the cameras.
    ExpectRecovers(*frame, gauge, 0.5, 6.0);
    Eigen::Vector3d mean_up = Eigen::Vector3d::Zero();
    for (const CameraPose& camera : view.cameras) mean_up += CameraUp(camera.cam_from_world);
    EXPECT_GT(AngleBetweenDeg(mean_up, gauge.ApplyDirection(Eigen::Vector3d::UnitZ())), 15.0)
        << "the layout must be one where the naive mean up is wrong";
  }
}

TEST(ObjectFrameTest, ParallelXAxesFallBackToMeanUp) {
  // Two shots straight down the same line, one behind the other: the horizon is undetermined.
  std::mt19937_64 rng(3);
  const Similarity gauge = RandomSimilarity(&rng);
  std::vector<Rigid3d> cameras = {CameraAt({0.0, 0.0, 4.0, 0.0}), CameraAt({0.0, 0.0, 6.0, 0.0})};
  auto points = CylinderPoints(500, &rng);
  ReconstructionView view = MakeView(cameras, points, gauge);
  StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, ObjectFrameOptions());
  ASSERT_TRUE(frame.ok());
  EXPECT_EQ(frame->up_source, UpSource::kMeanUp);
  EXPECT_LT(AngleBetweenDeg(frame->Axis(2), gauge.ApplyDirection(Eigen::Vector3d::UnitZ())), 1.0);
}

TEST(ObjectFrameTest, CenterIsRobustToBackgroundPoints) {
  std::mt19937_64 rng(5);
  const Similarity gauge = RandomSimilarity(&rng);
  Layout layout = NoisyLayout(Ring(12, 30.0, 20.0), &rng, /*table=*/false);
  // A dense cluster of far clutter (a wall behind some cameras).
  for (int i = 0; i < 800; ++i)
    layout.points.push_back({Eigen::Vector3d(-7.0, 0.01 * i - 4.0, 0.5 + 0.001 * i), Eigen::Vector3d::UnitX()});
  ReconstructionView view = MakeView(layout.cameras, layout.points, gauge);
  StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, ObjectFrameOptions());
  ASSERT_TRUE(frame.ok());
  ExpectRecovers(*frame, gauge, 0.15, 3.0);
}

TEST(ObjectFrameTest, NeedsTwoRegisteredShots) {
  std::mt19937_64 rng(1);
  const Similarity gauge = RandomSimilarity(&rng);
  ReconstructionView view = MakeView({CameraAt({0, 20, 4, 0}), CameraAt({30, 20, 4, 0})}, CylinderPoints(200, &rng), gauge);
  view.cameras[1].registered = false;
  StatusOr<ObjectFrame> frame = EstimateObjectFrame(view, ObjectFrameOptions());
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.status().code(), StatusCode::kFailedPrecondition);
  ObjectFrameOptions bad;
  bad.trim_fraction = 1.0;
  EXPECT_EQ(bad.Check().code(), StatusCode::kInvalidArgument);
}

TEST(ObjectFrameTest, SphericalRoundTrip) {
  for (double az : {-170.0, -45.0, 0.0, 30.0, 179.0}) {
    for (double el : {-60.0, 0.0, 20.0, 80.0}) {
      const SphericalPose pose = SphericalFromPosition(PositionFromSpherical({az, el, 2.5}));
      EXPECT_NEAR(pose.azimuth_deg, az, 1e-9);
      EXPECT_NEAR(pose.elevation_deg, el, 1e-9);
      EXPECT_NEAR(pose.distance, 2.5, 1e-12);
    }
  }
  EXPECT_DOUBLE_EQ(WrapDegrees(190.0), -170.0);
  EXPECT_DOUBLE_EQ(WrapDegrees(-180.0), 180.0);
  EXPECT_NEAR(AngleBetweenDeg(Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY()), 90.0, 1e-12);
}

}  // namespace
}  // namespace viewsphere
