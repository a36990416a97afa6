// Scale sources without rendering: eq. 1 worked by hand, sensor resolution,
// model points, reference lengths, the inverse-variance combination and the
// dimension estimator on exact point sets.
#include "recon/measure/scale.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "recon/measure/measure.h"

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Seed 002 eq. 1 worked by hand:
//   M = f / (d - f); units per mm = M * px_per_mm * Z / f_px; m per unit = 1 / (1000 * units per mm).
// Row 1 (kermit-like Canon A10): M = 5.4 / 562.6 = 0.0095983; 0.0095983 * 122.315 * 2 / 660 = 0.0035576 -> 0.28109.
// Row 2 (synthetic-like 1.8 mm lens, 2 um pixels): M = 1.8 / 498.2 = 0.0036130; 0.0036130 * 500 * 0.125 / 900
//   = 0.00025090 -> 3.9856.
// Row 3 (35 mm lens, 4.3 um pixels, 1.2 m): M = 35 / 1165 = 0.030043; 0.030043 * 232.558 * 3 / 8140
//   = 0.0025750 -> 0.38836.
struct Eq1Row {
  ExifScaleInput input;
  double expected_m_per_unit;
};
const Eq1Row kEq1Table[] = {
    {{5.4, 3106.8 / 25.4, 0.568, 660.0, 2.0}, 0.28109},
    {{1.8, 500.0, 0.5, 900.0, 0.125}, 3.9856},
    {{35.0, 1.0 / 0.0043, 1.2, 8140.0, 3.0}, 0.38836},
};

TEST(ExifScaleTest, Eq1MatchesTheHandWorkedTable) {
  for (const Eq1Row& row : kEq1Table) {
    std::optional<double> s = ExifScaleMetresPerUnit(row.input);
    ASSERT_TRUE(s.has_value());
    EXPECT_NEAR(*s, row.expected_m_per_unit, 2e-4 * row.expected_m_per_unit) << row.input.focal_length_mm;
  }
}

TEST(ExifScaleTest, Eq1ScalesLinearlyWithDistanceAndDepth) {
  ExifScaleInput in = kEq1Table[0].input;
  const double base = *ExifScaleMetresPerUnit(in);
  in.subject_depth_units *= 2.0;  // the same scene twice as large in the model: half the scale
  EXPECT_NEAR(*ExifScaleMetresPerUnit(in), 0.5 * base, 1e-12);
}

TEST(ExifScaleTest, Eq1RejectsImpossibleInputs) {
  ExifScaleInput in = kEq1Table[0].input;
  in.subject_distance_m = 0.004;  // nearer than the focal length
  EXPECT_FALSE(ExifScaleMetresPerUnit(in).has_value());
  in = kEq1Table[0].input;
  in.subject_depth_units = 0.0;
  EXPECT_FALSE(ExifScaleMetresPerUnit(in).has_value());
  in = kEq1Table[0].input;
  in.sensor_px_per_mm = -1.0;
  EXPECT_FALSE(ExifScaleMetresPerUnit(in).has_value());
}

TEST(ExifScaleTest, SensorResolutionFollowsResizedImages) {
  ExifInfo exif;
  EXPECT_FALSE(SensorPixelsPerMm(exif, 640).has_value());
  exif.focal_plane_x_resolution = 3106.8;
  exif.focal_plane_resolution_unit = 2;  // inch
  EXPECT_NEAR(*SensorPixelsPerMm(exif, 640), 122.315, 1e-3);
  exif.pixel_x_dimension = 640;
  EXPECT_NEAR(*SensorPixelsPerMm(exif, 320), 61.157, 1e-3);  // the model image is half as wide
  exif.focal_plane_resolution_unit = 3;                      // cm
  exif.pixel_x_dimension.reset();
  EXPECT_NEAR(*SensorPixelsPerMm(exif, 640), 310.68, 1e-6);
  // Without a focal-plane resolution: the sensor table, whose width is the long side (portrait too).
  ExifInfo table;
  table.make = "Canon";
  table.model = "Canon PowerShot A10";
  EXPECT_NEAR(*SensorPixelsPerMm(table, 640, 480), 640 / 5.23, 1e-9);
  EXPECT_NEAR(*SensorPixelsPerMm(table, 480, 640), 640 / 5.23, 1e-9);
}

SparseModel TwoCameraModel() {
  SparseModel model;
  CameraIntrinsics k;
  k.width = 100;
  k.height = 100;
  k.params = {100, 100, 50, 50};
  model.cameras[1] = ModelCamera{1, k};
  for (image_id_t id : {1u, 2u}) {
    ModelImage image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = "img" + std::to_string(id) + ".jpg";
    image.cam_from_world = LookAt(Eigen::Vector3d(id == 1 ? -1.0 : 1.0, 0.0, 0.0), Eigen::Vector3d(0, 0, 5),
                                  -Eigen::Vector3d::UnitY());
    model.images[id] = image;
  }
  return model;
}

TEST(ReferenceScaleTest, ResolvesPointsAndCameraCentres) {
  const SparseModel model = TwoCameraModel();
  StatusOr<Eigen::Vector3d> p = ResolveModelPoint(model, "1.5,-2,3e-1");
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_TRUE(p->isApprox(Eigen::Vector3d(1.5, -2.0, 0.3)));
  StatusOr<Eigen::Vector3d> c = ResolveModelPoint(model, "img2.jpg");
  ASSERT_TRUE(c.ok());
  EXPECT_NEAR((*c - Eigen::Vector3d(1, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_EQ(ResolveModelPoint(model, "1,2").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ResolveModelPoint(model, "1,x,2").status().code(), StatusCode::kInvalidArgument);
  const Status missing = ResolveModelPoint(model, "nope.jpg").status();
  EXPECT_EQ(missing.code(), StatusCode::kNotFound);
  EXPECT_NE(missing.message().find("img1.jpg"), std::string::npos) << "lists image names: " << missing.message();
}

TEST(ReferenceScaleTest, DistanceBetweenCameraCentres) {
  const SparseModel model = TwoCameraModel();  // centres 2 units apart
  StatusOr<ScaleEstimate> s = EstimateScaleFromReference(model, {"img1.jpg", "img2.jpg", 500.0, 1.0});
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_NEAR(s->m_per_unit, 0.25, 1e-12);
  EXPECT_NEAR(s->relative_sigma, 0.002, 1e-12);
  EXPECT_EQ(s->source, "reference");
  EXPECT_EQ(EstimateScaleFromReference(model, {"img1.jpg", "img1.jpg", 500.0, 1.0}).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(EstimateScaleFromReference(model, {"img1.jpg", "img2.jpg", 0.0, 1.0}).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(CombineScaleTest, InverseVarianceInLogSpace) {
  // w = 1 / sigma^2: 10000 and 100; log mean = 100 ln 1.1 / 10100 -> 1.000944; sigma = 1 / sqrt(10100).
  ScaleEstimate a{"marker", 1.0, 0.01, 3, "a"};
  ScaleEstimate b{"exif", 1.1, 0.1, 20, "b"};
  StatusOr<ScaleEstimate> c = CombineScaleEstimates({b, a});
  ASSERT_TRUE(c.ok());
  EXPECT_NEAR(c->m_per_unit, 1.000944, 1e-6);
  EXPECT_NEAR(c->relative_sigma, 0.0099504, 1e-6);
  EXPECT_EQ(c->source, "marker+exif");
  EXPECT_EQ(c->num_samples, 23);
  EXPECT_EQ(CombineScaleEstimates({}).status().code(), StatusCode::kNotFound);
  StatusOr<ScaleEstimate> single = CombineScaleEstimates({b});
  EXPECT_EQ(single->m_per_unit, 1.1);
}

// Area-uniform samples on the surface of a w x d x h box standing on z = 0, turned by `deg` about z.
std::vector<Eigen::Vector3d> BoxSurface(double w, double d, double h, double deg, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double a = deg * kPi / 180.0;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double areas[3] = {w * d, w * h, d * h};
  const double total = areas[0] + areas[1] + areas[2];
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < n; ++i) {
    const double pick = u(rng) * total;
    const double s = u(rng), t = u(rng), side = u(rng) < 0.5 ? 0.0 : 1.0;
    Eigen::Vector3d p;
    if (pick < areas[0]) p = {(s - 0.5) * w, (t - 0.5) * d, side * h};
    else if (pick < areas[0] + areas[1]) p = {(s - 0.5) * w, (side - 0.5) * d, t * h};
    else p = {(side - 0.5) * w, (s - 0.5) * d, t * h};
    out.push_back(R * p);
  }
  return out;
}

TEST(DimensionsTest, MinAreaRectangleOfATurnedBox) {
  const std::vector<Eigen::Vector3d> points = BoxSurface(0.4, 0.2, 0.1, 30.0, 20000, 3);
  MeasureOptions options;
  options.low_quantile = 0.0;
  options.high_quantile = 1.0;
  const Dimensions dims = MeasureDimensions(points, 0.0, options);
  EXPECT_NEAR(dims.size.x(), 0.4, 0.002);
  EXPECT_NEAR(dims.size.y(), 0.2, 0.002);
  EXPECT_NEAR(dims.size.z(), 0.1, 1e-9);
  EXPECT_NEAR(dims.footprint_angle_deg, 30.0, 0.5);
  // Along the frame's axes the turned box looks larger: 0.4 cos30 + 0.2 sin30 = 0.446.
  options.footprint = MeasureOptions::Footprint::kObjectAxes;
  const Dimensions axes = MeasureDimensions(points, 0.0, options);
  EXPECT_NEAR(axes.size.x(), 0.4464, 0.003);
  // Without a known support the height is the z extent.
  EXPECT_NEAR(MeasureDimensions(points, std::nan(""), options).size.z(), 0.1, 1e-4);
}

TEST(DimensionsTest, QuantilesIgnoreAFewOutliers) {
  std::vector<Eigen::Vector3d> points = BoxSurface(0.3, 0.3, 0.2, 0.0, 10000, 5);
  for (int i = 0; i < 30; ++i) points.push_back(Eigen::Vector3d(0.0, 0.0, 1.0 + i));  // 0.3 % far above
  MeasureOptions options;
  const Dimensions dims = MeasureDimensions(points, 0.0, options);
  EXPECT_NEAR(dims.size.z(), 0.2, 0.005);
  EXPECT_NEAR(dims.size.x(), 0.3, 0.01);
}

}  // namespace
}  // namespace viewsphere
