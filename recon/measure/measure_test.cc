// MeasureSession on a rendered synthetic session: the EXIF, marker and
// reference scales against the known gauge, the object's dimensions against
// the synthetic truth, and the outcomes for bad sessions.
#include "recon/measure/measure.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/io/PointCloudIO.h>
#include <opencv2/aruco.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/exif.h"
#include "fixtures/synthetic_session.h"
#include "recon/sfm/colmap_model.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

constexpr double kMarkerSideM = 0.035;

MarkerScaleOptions Marker(double side_mm, const std::string& dictionary = "DICT_4X4_50") {
  MarkerScaleOptions options;
  options.marker_side_mm = side_mm;
  options.dictionary = dictionary;
  return options;
}

class MeasureSessionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string((fs::temp_directory_path() / ("vs_measure_" + std::to_string(::getpid()))).string());
    fs::remove_all(*dir_);
    SyntheticSessionOptions options = SmallSessionOptions(480, 360, 420.0, 8, 4, 3000);
    options.ring_elevation_deg = 30.0;
    auto session = MakeDefaultSyntheticSession(*dir_, options);
    ASSERT_TRUE(session.ok()) << session.status().ToString();
    world_ = session->world.release();
    truth_ = new SyntheticSessionTruth(session->truth);
    const Eigen::AlignedBox3d bounds = world_->ObjectBounds();
    ASSERT_TRUE(CompositeTableMarker(*dir_, *world_, session->renderer.get(), *truth_, options.render,
                                     Eigen::Vector3d(bounds.max().x() + 0.03, 0.0, 0.0), kMarkerSideM, 7)
                    .ok());
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete truth_;
    delete world_;
    delete dir_;
  }
  static double TrueScale() { return 1.0 / truth_->model_from_world.scale; }
  static std::string* dir_;
  static SyntheticWorld* world_;
  static SyntheticSessionTruth* truth_;
};
std::string* MeasureSessionTest::dir_ = nullptr;
SyntheticWorld* MeasureSessionTest::world_ = nullptr;
SyntheticSessionTruth* MeasureSessionTest::truth_ = nullptr;

TEST_F(MeasureSessionTest, ExifScaleMatchesTheGauge) {
  MeasureOptions options;
  StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_TRUE(r->scale.has_value());
  EXPECT_EQ(r->scale->source, "exif");
  EXPECT_EQ(r->exif_shots.size(), truth_->image_names.size());
  // SubjectDistance is exact here; eq. 1's thin-lens magnification f / (d - f)
  // against a pinhole camera leaves a bias of f / d (~0.2 %).
  EXPECT_NEAR(r->scale->m_per_unit, TrueScale(), 0.004 * TrueScale());
  EXPECT_NEAR(r->scale->relative_sigma, 0.05, 0.001);  // the systematic floor dominates
  EXPECT_EQ(r->points_source, "sparse");
}

TEST_F(MeasureSessionTest, SparseDimensionsMatchTheTruth) {
  MeasureOptions options;
  options.footprint = MeasureOptions::Footprint::kObjectAxes;
  StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const Eigen::Vector3d mm = *r->DimensionsMm();
  const Eigen::Vector3d& truth = truth_->object_dimensions_mm;
  EXPECT_NEAR(mm.z(), truth.z(), 0.03 * truth.z()) << "height";
  // The handle and the fin are thin: few sparse points reach their tips, and
  // the 1-99 % quantiles cut them (measured -8 % and -10 %).
  EXPECT_NEAR(mm.x(), truth.x(), 0.12 * truth.x()) << "width";
  EXPECT_NEAR(mm.y(), truth.y(), 0.12 * truth.y()) << "depth";
  EXPECT_LT(mm.x(), truth.x());
  EXPECT_LT(mm.y(), truth.y());
}

TEST_F(MeasureSessionTest, MarkerScaleMatchesTheGauge) {
  MeasureOptions options;
  options.use_exif = false;
  options.marker = Marker(1000.0 * kMarkerSideM);
  StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_TRUE(r->scale.has_value()) << (r->notes.empty() ? "" : r->notes[0]);
  EXPECT_EQ(r->scale->source, "marker");
  ASSERT_EQ(r->markers.size(), 1u);
  EXPECT_EQ(r->markers[0].marker_id, 7);
  EXPECT_GE(r->markers[0].num_views, 4);
  EXPECT_LT(r->markers[0].rms_reprojection_px, 1.0);
  // The goal is 1 %. With the edge-line corners +0.07 % here; OpenCV's sub-pixel
  // corners alone sit inside the ~45 px marker (+0.5 %), contour refinement +2.6 %.
  EXPECT_NEAR(r->scale->m_per_unit, TrueScale(), 0.003 * TrueScale());
  EXPECT_LT(r->scale->relative_sigma, 0.01);
}

TEST_F(MeasureSessionTest, EdgeRefinementRemovesTheCornerBias) {
  auto error = [&](bool refine) {
    MeasureOptions options;
    options.use_exif = false;
    options.marker = Marker(1000.0 * kMarkerSideM);
    options.marker->refine_edges = refine;
    StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
    EXPECT_TRUE(r.ok() && r->scale.has_value());
    return r.ok() && r->scale ? std::abs(r->scale->m_per_unit / TrueScale() - 1.0) : 1.0;
  };
  const double refined = error(true), detector = error(false);
  EXPECT_LT(refined, 0.5 * detector) << "refined " << refined << ", detector corners " << detector;
}

TEST_F(MeasureSessionTest, MarkerOfAnotherDictionaryIsNotFound) {
  MeasureOptions options;
  options.use_exif = false;
  options.marker = Marker(50.0, "DICT_6X6_250");
  StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->scale.has_value());
  ASSERT_FALSE(r->notes.empty());
  EXPECT_NE(r->notes[0].find("DICT_6X6_250"), std::string::npos) << r->notes[0];
}

TEST_F(MeasureSessionTest, ReferenceBetweenCameraCentresAndCombination) {
  // The true distance between the first and the fifth camera centre.
  const double true_mm =
      1000.0 * (CameraCenter(truth_->cam_from_world[0]) - CameraCenter(truth_->cam_from_world[4])).norm();
  MeasureOptions options;
  options.reference = ReferenceLength{truth_->image_names[0], truth_->image_names[4], true_mm, 0.5};
  options.marker = Marker(1000.0 * kMarkerSideM);
  options.points = std::make_pair(truth_->image_names[0], truth_->image_names[4]);
  StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->estimates.size(), 3u);
  const ScaleEstimate& reference = r->estimates[2];
  EXPECT_EQ(reference.source, "reference");
  EXPECT_NEAR(reference.m_per_unit, TrueScale(), 1e-9 * TrueScale());
  EXPECT_EQ(r->scale->source, "reference+marker+exif");
  EXPECT_NEAR(r->scale->m_per_unit, TrueScale(), 0.002 * TrueScale());
  EXPECT_LT(r->scale->relative_sigma, reference.relative_sigma);
  // --points between the same cameras gives back the reference distance.
  const nlohmann::json j = MeasureResultToJson(*r);
  EXPECT_NEAR(j.at("distance_mm").get<double>(), true_mm, 0.002 * true_mm);
  for (const char* key : {"height", "width", "depth"}) EXPECT_TRUE(j.at("dimensions_mm").at(key).is_number());
  EXPECT_EQ(j.at("scale_source"), "reference+marker+exif");
}

TEST_F(MeasureSessionTest, DenseCloudDimensionsMatchTheTruth) {
  // A dense cloud on the true surface (in the model gauge): it is preferred
  // over the sparse points and gives the dimensions within a percent.
  const fs::path copy = fs::path(*dir_ + "_dense");
  fs::remove_all(copy);
  fs::create_directories(copy / "dense");
  fs::copy(fs::path(*dir_) / "model", copy / "model", fs::copy_options::recursive);
  fs::copy(fs::path(*dir_) / "shots", copy / "shots", fs::copy_options::recursive);
  open3d::geometry::PointCloud cloud;
  for (const SurfaceSample& s : world_->SampleSurface(60000, 11, true))
    cloud.points_.push_back(truth_->model_from_world.Apply(s.position));
  ASSERT_TRUE(open3d::io::WritePointCloud((copy / "dense" / "cleaned.ply").string(), cloud));
  MeasureOptions options;
  options.footprint = MeasureOptions::Footprint::kObjectAxes;
  options.low_quantile = 0.0;  // the cloud is exact: the full extent
  options.high_quantile = 1.0;
  StatusOr<MeasureResult> r = MeasureSession(copy.string(), options);
  fs::remove_all(copy);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->points_source, "dense/cleaned.ply");
  const Eigen::Vector3d units = r->dimensions_units;
  const Eigen::Vector3d truth_units = truth_->object_dimensions_mm / 1000.0 * truth_->model_from_world.scale;
  EXPECT_NEAR(units.z(), truth_units.z(), 0.01 * truth_units.z());
  EXPECT_NEAR(units.x(), truth_units.x(), 0.01 * truth_units.x());
  EXPECT_NEAR(units.y(), truth_units.y(), 0.01 * truth_units.y());
}

TEST_F(MeasureSessionTest, NoScaleSourceReportsUnitsOrFailsWhenRequired) {
  MeasureOptions options;
  options.use_exif = false;
  StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->scale.has_value());
  EXPECT_GT(r->dimensions_units.z(), 0.0);
  ASSERT_FALSE(r->notes.empty());
  EXPECT_NE(r->notes.back().find("--reference-mm"), std::string::npos);
  const nlohmann::json j = MeasureResultToJson(*r);
  EXPECT_TRUE(j.at("scale_m_per_unit").is_null());
  EXPECT_TRUE(j.at("dimensions_mm").at("height").is_null());
  options.require_scale = true;
  const Status required = MeasureSession(*dir_, options).status();
  EXPECT_EQ(required.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(required.message().find("--marker-mm"), std::string::npos) << required.message();
}

TEST_F(MeasureSessionTest, MeasureJsonRoundTrip) {
  MeasureOptions options;
  StatusOr<MeasureResult> r = MeasureSession(*dir_, options);
  ASSERT_TRUE(r.ok());
  ASSERT_TRUE(WriteMeasureJson(*dir_, *r).ok());
  StatusOr<std::optional<ScaleEstimate>> back = ReadMeasuredScale(*dir_);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_TRUE(back->has_value());
  EXPECT_DOUBLE_EQ((*back)->m_per_unit, r->scale->m_per_unit);
  fs::remove(fs::path(*dir_) / "measure.json");
}

// A model of `n` images without points, and shots without EXIF.
std::string TinySession(const std::string& name, int n, bool with_points) {
  const fs::path dir = fs::temp_directory_path() / (name + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "shots");
  SparseModel model;
  CameraIntrinsics k;
  k.width = 64;
  k.height = 48;
  k.params = {60, 60, 32, 24};
  model.cameras[1] = ModelCamera{1, k};
  for (int i = 1; i <= n; ++i) {
    ModelImage image;
    image.image_id = i;
    image.camera_id = 1;
    image.name = std::to_string(i) + ".jpg";
    const double a = 0.5 * i;
    image.cam_from_world = LookAt(Eigen::Vector3d(3 * std::cos(a), 3 * std::sin(a), 1.0), Eigen::Vector3d::Zero(),
                                  Eigen::Vector3d::UnitZ());
    model.images[image.image_id] = image;
    cv::imwrite((dir / "shots" / image.name).string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar(100, 100, 100)));
  }
  if (with_points) {
    for (int p = 1; p <= 100; ++p) {
      ModelPoint3D point;
      point.point3D_id = p;
      point.xyz = Eigen::Vector3d(0.01 * (p % 10), 0.01 * (p / 10), 0.005 * p);
      model.points3D[p] = point;
    }
  }
  EXPECT_TRUE(WriteSparseModel(model, (dir / "model").string(), ModelFormat::kBinary).ok());
  return dir.string();
}

TEST(MeasureBadInputTest, MissingTinyAndEmptyModels) {
  EXPECT_EQ(MeasureSession("/nonexistent/session", MeasureOptions()).status().code(), StatusCode::kNotFound);
  const std::string one = TinySession("vs_measure_one_", 1, false);
  EXPECT_EQ(MeasureSession(one, MeasureOptions()).status().code(), StatusCode::kFailedPrecondition);
  fs::remove_all(one);
  const std::string empty = TinySession("vs_measure_empty_", 4, false);
  const Status no_points = MeasureSession(empty, MeasureOptions()).status();
  EXPECT_EQ(no_points.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(no_points.message().find("points"), std::string::npos) << no_points.message();
  fs::remove_all(empty);
}

TEST(MeasureBadInputTest, NoExifSaysWhatIsMissing) {
  const std::string dir = TinySession("vs_measure_noexif_", 4, true);
  StatusOr<SessionModel> session = LoadSessionModel(dir);
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  const Status s = EstimateScaleFromExif(*session, ExifScaleOptions()).status();
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(s.message().find("4 without EXIF FocalLength"), std::string::npos) << s.message();
  // The whole measurement still works, in model units, with the note.
  StatusOr<MeasureResult> r = MeasureSession(dir, MeasureOptions());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->scale.has_value());
  EXPECT_EQ(r->volume_source.rfind("cameras", 0), 0u);
  EXPECT_NEAR(r->dimensions_units.z(), 0.5, 0.02);  // z = 0.005 .. 0.5 (no support known)
  fs::remove_all(dir);
}

}  // namespace
}  // namespace viewsphere
