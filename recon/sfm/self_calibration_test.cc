// Self-calibration on a ring of synthetic renders (640x480, true focal
// 560 px, 30° steps at 20° elevation) with known answers: an EXIF focal prior
// 10 % off refines to the true focal within 1 % as one focal (fx = fy) with
// the principal point left at the centre; a calibrated camera stays
// bit-identical through every adjustment; with too few shots nothing is
// refined. The model-quality check passes the ring and flags a model whose
// shots are too close together to measure depth.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "capture/exif.h"
#include "fixtures/renderer.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/eval.h"
#include "recon/sfm/incremental_sfm.h"
#include "recon/sfm/model_quality.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr double kDeg = M_PI / 180.0;
constexpr int kWidth = 640;
constexpr int kHeight = 480;
constexpr double kFocalPx = 560.0;
constexpr int kViews = 12;
constexpr double kStepDeg = 30.0;

CameraIntrinsics TrueIntrinsics() {
  CameraIntrinsics intrinsics;
  intrinsics.model = "PINHOLE";
  intrinsics.width = kWidth;
  intrinsics.height = kHeight;
  intrinsics.params = {kFocalPx, kFocalPx, 0.5 * kWidth, 0.5 * kHeight};
  intrinsics.source = "synthetic";
  return intrinsics;
}

// The ring rendered once; each view as a JPEG (quality 100) carrying EXIF
// whose focal prior is 1.1 x the truth (ExifForIntrinsics makes COLMAP and
// the engine read exactly that prior).
class SelfCalibrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::string pattern = ::testing::TempDir() + "/selfcal_XXXXXX";
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = new std::string(pattern);
    SyntheticWorld world{SyntheticSceneOptions()};
    StatusOr<std::unique_ptr<Renderer>> renderer = Renderer::Create();
    ASSERT_TRUE(renderer.ok()) << renderer.status().ToString();
    const Eigen::AlignedBox3d bounds = world.ObjectBounds();
    const Eigen::Vector3d center = bounds.center();
    const double distance =
        std::max(bounds.sizes().z(), 0.6 * bounds.sizes().head<2>().norm()) * kFocalPx / (0.6 * kHeight);
    CameraIntrinsics prior = TrueIntrinsics();
    prior.params[0] = prior.params[1] = 1.1 * kFocalPx;
    const ExifInfo exif = ExifForIntrinsics(prior);
    truth_ = new std::map<std::string, Rigid3d>();
    for (int v = 0; v < kViews; ++v) {
      const double az = v * kStepDeg * kDeg, el = 20.0 * kDeg;
      const Eigen::Vector3d eye =
          center + distance * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const Rigid3d pose = LookAt(eye, center, Eigen::Vector3d::UnitZ());
      RenderOptions options;
      options.msaa_samples = 4;
      StatusOr<RenderResult> render = (*renderer)->Render(world, TrueIntrinsics(), pose, options);
      ASSERT_TRUE(render.ok()) << render.status().ToString();
      std::vector<uint8_t> jpeg;
      ASSERT_TRUE(cv::imencode(".jpg", render->image, jpeg, {cv::IMWRITE_JPEG_QUALITY, 100}));
      const std::string name = "view" + std::to_string(v) + ".jpg";
      ASSERT_TRUE(WriteExifToBuffer(exif, &jpeg, name).ok());
      std::ofstream(*dir_ + "/" + name, std::ios::binary).write(reinterpret_cast<const char*>(jpeg.data()), jpeg.size());
      (*truth_)[name] = pose;
    }
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete truth_;
  }

  // The first `count` views through the step API (each matched with the two
  // before it and the first), then one global adjustment.
  static std::unique_ptr<IncrementalSfm> Run(const std::string& tag, std::optional<CameraIntrinsics> known,
                                             int count = kViews) {
    IncrementalSfmOptions options;
    options.workspace_dir = *dir_ + "/work_" + tag;
    options.known_intrinsics = known;
    auto sfm = std::make_unique<IncrementalSfm>(options);
    EXPECT_TRUE(sfm->Begin().ok());
    std::vector<std::string> added;
    for (int v = 0; v < count; ++v) {
      StatusOr<ImageAddResult> add = sfm->AddImage(*dir_ + "/view" + std::to_string(v) + ".jpg");
      EXPECT_TRUE(add.ok()) << add.status().ToString();
      if (!add.ok()) return nullptr;
      std::vector<std::string> partners(added.end() - std::min<size_t>(2, added.size()), added.end());
      if (added.size() > 2) partners.push_back(added.front());
      EXPECT_TRUE(sfm->Match(add->name, partners).ok());
      added.push_back(add->name);
      StatusOr<RegisterResult> result = sfm->RegisterNext(add->name);
      EXPECT_TRUE(result.ok()) << result.status().ToString();
      if (result.ok() &&
          (result->outcome == RegisterOutcome::kRegistered || result->outcome == RegisterOutcome::kInitialized)) {
        EXPECT_TRUE(sfm->Triangulate().ok());
        EXPECT_TRUE(sfm->Adjust(AdjustScope::kLocal).ok());
        if (sfm->GlobalAdjustDue()) {
          EXPECT_TRUE(sfm->Adjust(AdjustScope::kGlobal).ok());
        }
      }
    }
    EXPECT_TRUE(sfm->Adjust(AdjustScope::kGlobal).ok());
    return sfm;
  }

  static std::string* dir_;
  static std::map<std::string, Rigid3d>* truth_;
};

std::string* SelfCalibrationTest::dir_ = nullptr;
std::map<std::string, Rigid3d>* SelfCalibrationTest::truth_ = nullptr;

TEST_F(SelfCalibrationTest, ExifPriorTenPercentOffRefinesToTheTrueFocalWithOneFocal) {
  std::unique_ptr<IncrementalSfm> sfm = Run("exif", std::nullopt);
  ASSERT_NE(sfm, nullptr);
  ASSERT_EQ(sfm->NumRegistered(), kViews);
  const IntrinsicsReport report = sfm->Intrinsics();
  EXPECT_EQ(report.prior.model, "SIMPLE_RADIAL");
  EXPECT_EQ(report.prior.source, "exif");
  EXPECT_NEAR(report.prior.params[0], 1.1 * kFocalPx, 1e-6 * kFocalPx);
  const CameraIntrinsics& camera = sfm->model().cameras.at(1).intrinsics;
  EXPECT_EQ(camera.model, "SIMPLE_RADIAL");
  EXPECT_EQ(camera.fx(), camera.fy());
  // The principal point never moves from the image centre.
  EXPECT_EQ(camera.cx(), 0.5 * kWidth);
  EXPECT_EQ(camera.cy(), 0.5 * kHeight);
  EXPECT_TRUE(report.refined);
  EXPECT_FALSE(report.fixed);
  std::printf("EXIF prior %.1f px -> refined %.2f px (truth %.1f px, %+.3f %%), k %.5f; %s\n", report.prior.fx(),
              camera.fx(), kFocalPx, 100.0 * (camera.fx() / kFocalPx - 1.0), camera.params[3],
              report.Describe().c_str());
  EXPECT_LT(std::abs(camera.fx() / kFocalPx - 1.0), 0.01) << report.Describe();
  EXPECT_NEAR(report.focal_change, camera.fx() / report.prior.fx() - 1.0, 1e-12);
  EXPECT_THAT(report.Describe(), HasSubstr("exif prior"));
  StatusOr<PoseErrors> errors = ComparePoses(ModelPoses(sfm->model()), *truth_);
  ASSERT_TRUE(errors.ok()) << errors.status().ToString();
  std::printf("rotation error median %.3f deg max %.3f deg\n", errors->median_rotation_deg, errors->max_rotation_deg);
  EXPECT_LT(errors->median_rotation_deg, 0.5);
  const ModelQuality quality = sfm->Quality();
  std::printf("%s\n", quality.Describe().c_str());
  EXPECT_FALSE(quality.suspicious) << quality.Describe();
  EXPECT_GT(quality.median_tri_angle_deg, 5.0);
}

TEST_F(SelfCalibrationTest, CalibratedIntrinsicsStayBitIdenticalThroughAdjustment) {
  std::unique_ptr<IncrementalSfm> sfm = Run("known", TrueIntrinsics());
  ASSERT_NE(sfm, nullptr);
  ASSERT_EQ(sfm->NumRegistered(), kViews);
  const CameraIntrinsics& camera = sfm->model().cameras.at(1).intrinsics;
  EXPECT_EQ(camera.model, "PINHOLE");
  EXPECT_EQ(camera.params, TrueIntrinsics().params);  // bit-identical, not merely close
  const IntrinsicsReport report = sfm->Intrinsics();
  EXPECT_TRUE(report.fixed);
  EXPECT_FALSE(report.refined);
  EXPECT_EQ(report.focal_change, 0.0);
  EXPECT_THAT(report.Describe(), HasSubstr("kept fixed"));
}

TEST_F(SelfCalibrationTest, FewShotsLeaveThePriorUntouched) {
  // Three shots: fewer than SelfCalibrationOptions::min_registered (5).
  std::unique_ptr<IncrementalSfm> sfm = Run("few", std::nullopt, 3);
  ASSERT_NE(sfm, nullptr);
  ASSERT_GE(sfm->NumRegistered(), 2);
  ASSERT_LT(sfm->NumRegistered(), IncrementalSfmOptions().self_calibration.min_registered);
  const IntrinsicsReport report = sfm->Intrinsics();
  EXPECT_FALSE(report.refined);
  EXPECT_EQ(report.current.params, report.prior.params);
  EXPECT_THAT(report.Describe(), HasSubstr("not refined"));
}

TEST(SelfCalibrationOptionsTest, UnsupportedModelIsRefused) {
  IncrementalSfmOptions options;
  options.workspace_dir = "/tmp/unused";
  options.self_calibration.model = "PINHOLE";
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(options.Check().message(), HasSubstr("SIMPLE_RADIAL or RADIAL"));
  options.self_calibration.model = "RADIAL";
  EXPECT_TRUE(options.Check().ok());
}

// Shots 2 cm apart looking at points 4 m away: every point is seen under
// less than 1°, the depth is unmeasured, and the check must say so.
TEST(ModelQualityTest, ShotsTooCloseTogetherAreFlaggedAndARingIsNot) {
  auto make_model = [](double step_deg, double radius) {
    SparseModel model;
    model.cameras[1] = ModelCamera{1, TrueIntrinsics()};
    std::vector<Eigen::Vector3d> points;
    for (int i = 0; i < 200; ++i)
      points.push_back(Eigen::Vector3d(0.3 * std::sin(i * 1.7), 0.3 * std::cos(i * 2.3), 0.3 * std::sin(i * 0.9)));
    for (int v = 0; v < 6; ++v) {
      const double az = v * step_deg * kDeg;
      const Eigen::Vector3d eye(radius * std::cos(az), radius * std::sin(az), 1.0);
      ModelImage image;
      image.image_id = v + 1;
      image.camera_id = 1;
      image.name = "v" + std::to_string(v);
      image.cam_from_world = LookAt(eye, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
      for (size_t p = 0; p < points.size(); ++p) {
        const Eigen::Vector3d x = image.cam_from_world * points[p];
        ModelPoint2D point2D;
        point2D.xy = Eigen::Vector2d(kFocalPx * x.x() / x.z() + 320.0, kFocalPx * x.y() / x.z() + 240.0);
        point2D.point3D_id = p + 1;
        image.points2D.push_back(point2D);
      }
      model.images[image.image_id] = image;
    }
    for (size_t p = 0; p < points.size(); ++p) {
      ModelPoint3D point;
      point.point3D_id = p + 1;
      point.xyz = points[p];
      for (int v = 0; v < 6; ++v) point.track.push_back({static_cast<image_id_t>(v + 1), static_cast<uint32_t>(p)});
      model.points3D[point.point3D_id] = point;
    }
    return model;
  };
  const IntrinsicsReport fixed = MakeIntrinsicsReport(TrueIntrinsics(), TrueIntrinsics(), true, false);
  const ModelQuality ring = AssessModel(make_model(20.0, 4.0), fixed);
  EXPECT_FALSE(ring.suspicious) << ring.Describe();
  EXPECT_NEAR(ring.mean_track_length, 6.0, 1e-12);
  EXPECT_LT(ring.rms_reprojection_px, 1e-6);
  EXPECT_GT(ring.median_tri_angle_deg, 80.0);  // 100° of azimuth around the points
  const ModelQuality close = AssessModel(make_model(0.3, 4.0), fixed);
  EXPECT_TRUE(close.suspicious);
  EXPECT_LT(close.median_tri_angle_deg, 2.0);
  EXPECT_GT(close.small_angle_fraction, 0.9);
  EXPECT_LT(close.rms_reprojection_px, 1e-6) << "a low reprojection error must not hide it";
  EXPECT_THAT(close.Describe(), HasSubstr("SUSPICIOUS"));
  EXPECT_THAT(close.Describe(), HasSubstr("median triangulation angle"));
  // A self-calibrated focal 40 % away from its EXIF prior is flagged too.
  CameraIntrinsics exif = TrueIntrinsics();
  exif.source = "exif";
  CameraIntrinsics moved = exif;
  moved.params[0] = moved.params[1] = 1.4 * kFocalPx;
  const ModelQuality drifted = AssessModel(make_model(20.0, 4.0), MakeIntrinsicsReport(exif, moved, false, true));
  EXPECT_TRUE(drifted.suspicious);
  EXPECT_THAT(drifted.Describe(), HasSubstr("EXIF prior"));
}

}  // namespace
}  // namespace viewsphere
