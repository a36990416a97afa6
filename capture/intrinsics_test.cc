#include "capture/intrinsics.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace viewsphere {
namespace {

const std::string kDatasets = std::string(VIEWSPHERE_SOURCE_DIR) + "/../shared/datasets";

CameraIntrinsics Make(const std::string& model, std::vector<double> params, int w = 640, int h = 480) {
  CameraIntrinsics k;
  k.model = model;
  k.width = w;
  k.height = h;
  k.params = std::move(params);
  return k;
}

ExifInfo ReadDatasetExif(const std::string& relative) {
  StatusOr<ExifInfo> exif = ReadExif(kDatasets + "/" + relative);
  EXPECT_TRUE(exif.ok()) << exif.status().ToString();
  return exif.ok() ? *exif : ExifInfo{};
}

cv::Size ImageSize(const std::string& relative) {
  cv::Mat image = cv::imread(kDatasets + "/" + relative, cv::IMREAD_UNCHANGED | cv::IMREAD_IGNORE_ORIENTATION);
  EXPECT_FALSE(image.empty()) << relative;
  return image.size();
}

double RelativeError(double value, double truth) { return std::abs(value - truth) / truth; }

// --- Models and parsing ----------------------------------------------------

TEST(CameraIntrinsicsTest, AccessorsFollowEachModelsParameterOrder) {
  CameraIntrinsics simple = Make("SIMPLE_RADIAL", {500, 321, 239, -0.1});
  ASSERT_TRUE(simple.Check().ok());
  EXPECT_EQ(simple.fx(), 500);
  EXPECT_EQ(simple.fy(), 500);
  EXPECT_EQ(simple.cx(), 321);
  EXPECT_EQ(simple.cy(), 239);
  EXPECT_EQ(simple.DistortionCoeffs(), (std::vector<double>{-0.1, 0, 0, 0}));

  CameraIntrinsics radial = Make("RADIAL", {510, 320, 240, -0.1, 0.02});
  EXPECT_EQ(radial.DistortionCoeffs(), (std::vector<double>{-0.1, 0.02, 0, 0}));

  CameraIntrinsics opencv = Make("OPENCV", {500, 505, 322, 238, -0.1, 0.02, 0.001, -0.002});
  EXPECT_EQ(opencv.fy(), 505);
  EXPECT_EQ(opencv.cx(), 322);
  EXPECT_EQ(opencv.cy(), 238);
  EXPECT_EQ(opencv.DistortionCoeffs(), (std::vector<double>{-0.1, 0.02, 0.001, -0.002}));
  const cv::Matx33d K = opencv.K();
  EXPECT_EQ(K(0, 0), 500);
  EXPECT_EQ(K(1, 1), 505);
  EXPECT_EQ(K(0, 2), 322);
  EXPECT_EQ(K(1, 2), 238);
  EXPECT_EQ(K(2, 2), 1);
  // OpenCV's pixel centres are half a pixel left/up of COLMAP's.
  EXPECT_EQ(opencv.OpenCvK()(0, 2), 321.5);
  EXPECT_EQ(opencv.OpenCvK()(1, 2), 237.5);

  CameraIntrinsics pinhole = Make("SIMPLE_PINHOLE", {800, 320, 240});
  EXPECT_EQ(pinhole.DistortionCoeffs(), (std::vector<double>{0, 0, 0, 0}));
  EXPECT_EQ(CameraModelNumParams("OPENCV"), 8);
  EXPECT_EQ(CameraModelNumParams("RADIAL"), 5);
  EXPECT_EQ(CameraModelNumParams("FISHEYE_FOO"), 0);
}

// The one model table against COLMAP 3.8's numbering (src/base/camera_models.h:
// kModelId, kModelName, kNumParams, kParamsInfo).
TEST(CameraModelTableTest, AgreesWithColmapIdsAndParameterCounts) {
  struct Colmap {
    int id;
    const char* name;
    int num_params;
    const char* params;
  };
  const Colmap kColmap[] = {
      {0, "SIMPLE_PINHOLE", 3, "f,cx,cy"},
      {1, "PINHOLE", 4, "fx,fy,cx,cy"},
      {2, "SIMPLE_RADIAL", 4, "f,cx,cy,k"},
      {3, "RADIAL", 5, "f,cx,cy,k1,k2"},
      {4, "OPENCV", 8, "fx,fy,cx,cy,k1,k2,p1,p2"},
      {5, "OPENCV_FISHEYE", 8, "fx,fy,cx,cy,k1,k2,k3,k4"},
      {6, "FULL_OPENCV", 12, "fx,fy,cx,cy,k1,k2,p1,p2,k3,k4,k5,k6"},
      {7, "FOV", 5, "fx,fy,cx,cy,omega"},
      {8, "SIMPLE_RADIAL_FISHEYE", 4, "f,cx,cy,k"},
      {9, "RADIAL_FISHEYE", 5, "f,cx,cy,k1,k2"},
      {10, "THIN_PRISM_FISHEYE", 12, "fx,fy,cx,cy,k1,k2,p1,p2,k3,k4,sx1,sy1"},
  };
  ASSERT_EQ(CameraModels().size(), std::size(kColmap));
  for (const Colmap& c : kColmap) {
    const CameraModelInfo& m = CameraModels()[static_cast<size_t>(c.id)];
    EXPECT_EQ(m.colmap_id, c.id) << c.name;
    EXPECT_STREQ(m.name, c.name);
    EXPECT_EQ(m.num_params, c.num_params) << c.name;
    EXPECT_STREQ(m.param_names, c.params) << c.name;
    // The name list says whether the model has one focal length.
    EXPECT_EQ(m.single_focal, std::string(c.params).rfind("f,", 0) == 0) << c.name;
    // Counted from the names too.
    const std::string names = c.params;
    EXPECT_EQ(m.num_params, 1 + std::count(names.begin(), names.end(), ',')) << c.name;
    ASSERT_EQ(FindCameraModel(c.name), &m);
    ASSERT_EQ(FindCameraModelById(c.id), &m);
    // CameraIntrinsics computes with the first five; the rest are known by name only.
    EXPECT_EQ(m.supported, c.id <= 4) << c.name;
    EXPECT_EQ(CameraModelNumParams(c.name), m.supported ? c.num_params : 0) << c.name;
  }
  EXPECT_EQ(FindCameraModel("FISHEYE_FOO"), nullptr);
  EXPECT_EQ(FindCameraModel("pinhole"), nullptr);  // COLMAP's names are upper case
  EXPECT_EQ(FindCameraModelById(-1), nullptr);
  EXPECT_EQ(FindCameraModelById(11), nullptr);
  // A model COLMAP has but CameraIntrinsics does not is refused by name.
  EXPECT_NE(Make("FULL_OPENCV", std::vector<double>(12, 1.0)).Check().message().find("unknown camera model"),
            std::string::npos);
}

TEST(CameraIntrinsicsTest, CheckRejectsBadValuesWithReasons) {
  EXPECT_NE(Make("PINHOLE", {500, 500, 320}).Check().message().find("PINHOLE needs 4 values"), std::string::npos);
  EXPECT_NE(Make("FOO", {1}).Check().message().find("unknown camera model 'FOO'"), std::string::npos);
  EXPECT_FALSE(Make("PINHOLE", {-5, 500, 320, 240}).Check().ok());
  EXPECT_FALSE(Make("PINHOLE", {500, 500, 320, 240}, 0, 480).Check().ok());
  EXPECT_FALSE(Make("PINHOLE", {500, NAN, 320, 240}).Check().ok());
  Status outside = Make("PINHOLE", {500, 500, 700, 240}).Check();
  EXPECT_EQ(outside.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(outside.message().find("outside the 640x480 image"), std::string::npos) << outside.message();
}

TEST(CameraIntrinsicsTest, ParseCameraParamsReadsEveryModel) {
  StatusOr<CameraIntrinsics> k = ParseCameraParams("PINHOLE 520.5,521.25,320,240", 640, 480);
  ASSERT_TRUE(k.ok()) << k.status().ToString();
  EXPECT_EQ(k->model, "PINHOLE");
  EXPECT_EQ(k->params, (std::vector<double>{520.5, 521.25, 320, 240}));
  EXPECT_EQ(k->source, "user");
  EXPECT_EQ(k->width, 640);

  k = ParseCameraParams("  opencv 500, 500, 320, 240, -0.1, 0.01, 0, 0 ", 640, 480);
  ASSERT_TRUE(k.ok()) << k.status().ToString();
  EXPECT_EQ(k->model, "OPENCV");
  EXPECT_EQ(k->params.size(), 8u);
  for (const char* spec : {"SIMPLE_PINHOLE 500,320,240", "SIMPLE_RADIAL 500,320,240,0.1", "RADIAL 500,320,240,0.1,0"})
    EXPECT_TRUE(ParseCameraParams(spec, 640, 480).ok()) << spec;
  // Size unknown yet: the parameters alone are checked.
  EXPECT_TRUE(ParseCameraParams("PINHOLE 500,500,320,240", 0, 0).ok());
}

TEST(CameraIntrinsicsTest, ParseCameraParamsExplainsMistakes) {
  StatusOr<CameraIntrinsics> k = ParseCameraParams("PINHOLE 520,520,320", 640, 480);
  ASSERT_FALSE(k.ok());
  EXPECT_EQ(k.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(k.status().message(), "--camera-params: PINHOLE needs 4 values fx,fy,cx,cy, got 3");

  k = ParseCameraParams("PINHOLE 520,abc,320,240", 640, 480);
  ASSERT_FALSE(k.ok());
  EXPECT_NE(k.status().message().find("value 2 of PINHOLE is 'abc', not a number"), std::string::npos)
      << k.status().message();

  k = ParseCameraParams("FISHEYE 1,2,3", 640, 480);
  ASSERT_FALSE(k.ok());
  EXPECT_NE(k.status().message().find("unknown camera model 'FISHEYE'"), std::string::npos);
  EXPECT_NE(k.status().message().find("OPENCV"), std::string::npos);  // lists the known ones

  EXPECT_FALSE(ParseCameraParams("520,520,320,240", 640, 480).ok());
  EXPECT_FALSE(ParseCameraParams("PINHOLE 520,,320,240", 640, 480).ok());
  EXPECT_FALSE(ParseCameraParams("PINHOLE 520,520,320,240,", 640, 480).ok());
  EXPECT_FALSE(ParseCameraParams("PINHOLE 520,520,320,2400", 640, 480).ok());  // outside the image
  EXPECT_FALSE(ParseCameraParams("PINHOLE 0,520,320,240", 0, 0).ok());
}

TEST(CameraIntrinsicsTest, ParamsStringRoundTripsExactly) {
  CameraIntrinsics k = Make("OPENCV", {1.0 / 3.0 * 1000, 520.123, 320.1 + 1e-9, 239.999999999, -1e-7, 0.1, 0, 5e-5});
  const std::string text = k.ParamsString();
  EXPECT_EQ(std::count(text.begin(), text.end(), ','), 7);
  StatusOr<CameraIntrinsics> back = ParseCameraParams("OPENCV " + text, 640, 480);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->params, k.params);  // bit-exact
  EXPECT_EQ(Make("PINHOLE", {520.123, 520.123, 320, 240}).ParamsString(), "520.123,520.123,320,240");
}

TEST(CameraIntrinsicsTest, ScaledMapsPixelsOfTheResizedImage) {
  // A point projected with the scaled camera lands where the resized image has it.
  CameraIntrinsics k = Make("PINHOLE", {800, 810, 330, 250});
  CameraIntrinsics half = k.Scaled(320, 240);
  EXPECT_EQ(half.width, 320);
  EXPECT_EQ(half.params, (std::vector<double>{400, 405, 165, 125}));
  const double X = 0.1, Y = -0.05, Z = 1.0;
  const double u = k.fx() * X / Z + k.cx(), v = k.fy() * Y / Z + k.cy();
  EXPECT_DOUBLE_EQ(half.fx() * X / Z + half.cx(), u * 0.5);
  EXPECT_DOUBLE_EQ(half.fy() * Y / Z + half.cy(), v * 0.5);

  CameraIntrinsics simple = Make("SIMPLE_RADIAL", {500, 320, 240, -0.12});
  CameraIntrinsics uniform = simple.Scaled(1280, 960);
  EXPECT_EQ(uniform.model, "SIMPLE_RADIAL");
  EXPECT_EQ(uniform.params, (std::vector<double>{1000, 640, 480, -0.12}));
  // One focal cannot hold two scales: promoted, distortion kept.
  CameraIntrinsics stretched = simple.Scaled(1280, 480);
  EXPECT_EQ(stretched.model, "OPENCV");
  EXPECT_EQ(stretched.params, (std::vector<double>{1000, 500, 640, 240, -0.12, 0, 0, 0}));
  EXPECT_TRUE(stretched.Check().ok());
  EXPECT_EQ(Make("SIMPLE_PINHOLE", {500, 320, 240}).Scaled(1280, 480).model, "PINHOLE");
}

// --- EXIF ------------------------------------------------------------------

TEST(SensorTableTest, MatchesMakeAndModelCaseInsensitivelyWithoutMakePrefix) {
  EXPECT_EQ(SensorWidthMm("Canon", "Canon PowerShot A10"), 5.23);
  EXPECT_EQ(SensorWidthMm("canon", "POWERSHOT A10"), 5.23);
  EXPECT_EQ(SensorWidthMm("EASTMAN KODAK COMPANY", "KODAK Z612 ZOOM DIGITAL CAMERA"), 5.76);
  EXPECT_EQ(SensorWidthMm("NIKON CORPORATION", "NIKON D60"), 23.6);
  EXPECT_EQ(SensorWidthMm("LGE", "LM-V510N"), 5.64);
  EXPECT_EQ(SensorWidthMm("Canon", "Canon EOS 5D Mark III"), 36.0);
  EXPECT_FALSE(SensorWidthMm("NIKON CORPORATION", "NIKON D6000").has_value());
  EXPECT_FALSE(SensorWidthMm("Canon", "NIKON D60").has_value());  // brand must match
  EXPECT_FALSE(SensorWidthMm("viewsphere", "PINHOLE 500,500,320,240").has_value());
  EXPECT_FALSE(SensorWidthMm("", "").has_value());
}

TEST(ExifIntrinsicsTest, KermitFocalPlaneResolutionAgreesWithBundler) {
  const std::string image = "bundler_kermit/kermit000.jpg";
  const ExifInfo exif = ReadDatasetExif(image);
  ASSERT_TRUE(exif.focal_plane_x_resolution.has_value());
  const cv::Size size = ImageSize(image);
  std::optional<CameraIntrinsics> k = IntrinsicsFromExif(exif, size.width, size.height);
  ASSERT_TRUE(k.has_value());
  EXPECT_EQ(k->source, "exif");
  EXPECT_EQ(k->model, "PINHOLE");
  EXPECT_TRUE(k->Check().ok());
  EXPECT_EQ(k->cx(), 320);
  EXPECT_EQ(k->cy(), 240);
  // Focal lengths Bundler solved for the registered cameras (first value of
  // each camera's first line; 0 = not registered).
  std::ifstream in(kDatasets + "/bundler_kermit/results.example/bundle.out");
  ASSERT_TRUE(in.good());
  std::string line;
  std::getline(in, line);
  int num_cameras = 0, num_points = 0;
  in >> num_cameras >> num_points;
  ASSERT_EQ(num_cameras, 11);
  std::vector<double> focals;
  for (int i = 0; i < num_cameras; ++i) {
    double values[15];
    for (double& v : values) in >> v;
    if (values[0] > 0) focals.push_back(values[0]);
  }
  ASSERT_GE(focals.size(), 5u);
  std::sort(focals.begin(), focals.end());
  const double median = focals[focals.size() / 2];
  EXPECT_GE(k->fx(), focals.front());
  EXPECT_LE(k->fx(), focals.back());
  // Bundler's focals also absorb its radial distortion; EXIF is within 7 % of their median.
  EXPECT_LT(RelativeError(k->fx(), median), 0.07) << "exif " << k->fx() << " bundler median " << median;
  // The sensor table entry of this camera agrees with its own focal plane resolution.
  ExifInfo no_plane = exif;
  no_plane.focal_plane_x_resolution.reset();
  std::optional<CameraIntrinsics> table = IntrinsicsFromExif(no_plane, size.width, size.height);
  ASSERT_TRUE(table.has_value());
  EXPECT_EQ(table->source, "sensor-table");
  EXPECT_LT(RelativeError(table->fx(), k->fx()), 0.005);
}

TEST(ExifIntrinsicsTest, ResizedImageScalesByPixelXDimension) {
  ExifInfo exif = ReadDatasetExif("bundler_kermit/kermit000.jpg");
  std::optional<CameraIntrinsics> full = IntrinsicsFromExif(exif, 640, 480);
  ASSERT_TRUE(full.has_value());
  // The same EXIF on an image shrunk to half its capture width.
  exif.pixel_x_dimension = 1280;
  exif.focal_plane_x_resolution = *exif.focal_plane_x_resolution * 2;
  std::optional<CameraIntrinsics> same_sensor = IntrinsicsFromExif(exif, 640, 480);
  ASSERT_TRUE(same_sensor.has_value());
  EXPECT_NEAR(same_sensor->fx(), full->fx(), 1e-9 * full->fx());
  std::optional<CameraIntrinsics> shrunk = IntrinsicsFromExif(exif, 320, 240);
  ASSERT_TRUE(shrunk.has_value());
  EXPECT_NEAR(shrunk->fx(), full->fx() / 2, 1e-9 * full->fx());
  EXPECT_EQ(shrunk->cx(), 160);
}

TEST(ExifIntrinsicsTest, SceauxCastle35mmAndSensorTableAgreeWithKtxt) {
  const std::string image = "openmvg_sceaux_castle/images/100_7100.JPG";
  const ExifInfo exif = ReadDatasetExif(image);
  const cv::Size size = ImageSize(image);
  ASSERT_EQ(size, cv::Size(2832, 2128));
  std::ifstream in(kDatasets + "/openmvg_sceaux_castle/images/K.txt");
  double K[9];
  for (double& v : K) ASSERT_TRUE(in >> v);
  std::optional<CameraIntrinsics> k = IntrinsicsFromExif(exif, size.width, size.height);
  ASSERT_TRUE(k.has_value());
  EXPECT_EQ(k->source, "exif-35mm");
  EXPECT_LT(RelativeError(k->fx(), K[0]), 0.03) << k->fx() << " vs K.txt " << K[0];
  EXPECT_NEAR(k->cx(), K[2], 1.0);
  EXPECT_NEAR(k->cy(), K[5], 1.0);
  ExifInfo no35 = exif;
  no35.focal_length_35mm.reset();
  std::optional<CameraIntrinsics> table = IntrinsicsFromExif(no35, size.width, size.height);
  ASSERT_TRUE(table.has_value());
  EXPECT_EQ(table->source, "sensor-table");
  EXPECT_LT(RelativeError(table->fx(), K[0]), 0.03) << table->fx() << " vs K.txt " << K[0];
}

TEST(ExifIntrinsicsTest, LundDoorPortraitAgreesWithColmapReference) {
  const std::string image = "lund_door/images/DSC_0001.JPG";
  const ExifInfo exif = ReadDatasetExif(image);
  const cv::Size size = ImageSize(image);
  std::ifstream in(kDatasets + "/lund_door/colmap_ground_truth/cameras.txt");
  std::string line;
  double reference_f = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    int id, w, h;
    std::string model;
    fields >> id >> model >> w >> h >> reference_f;
    EXPECT_EQ(cv::Size(w, h), size);
  }
  ASSERT_GT(reference_f, 0);
  std::optional<CameraIntrinsics> k = IntrinsicsFromExif(exif, size.width, size.height);
  ASSERT_TRUE(k.has_value());
  EXPECT_EQ(k->source, "exif-35mm");
  EXPECT_LT(RelativeError(k->fx(), reference_f), 0.03) << k->fx() << " vs " << reference_f;
  ExifInfo no35 = exif;
  no35.focal_length_35mm.reset();
  std::optional<CameraIntrinsics> table = IntrinsicsFromExif(no35, size.width, size.height);
  ASSERT_TRUE(table.has_value());
  EXPECT_EQ(table->source, "sensor-table");
  EXPECT_LT(RelativeError(table->fx(), reference_f), 0.03) << table->fx() << " vs " << reference_f;
}

// SIMPLE_RADIAL focal of COLMAP's model of the snowmiku walk (cameras.bin).
double SnowmikuReferenceFocal(int* width) {
  std::ifstream in(kDatasets + "/snowmiku_plush/colmap_sparse_distorted/cameras.bin", std::ios::binary);
  uint64_t num_cameras = 0, w = 0, h = 0;
  int32_t camera_id = 0, model_id = 0;
  double f = 0;
  in.read(reinterpret_cast<char*>(&num_cameras), 8);
  in.read(reinterpret_cast<char*>(&camera_id), 4);
  in.read(reinterpret_cast<char*>(&model_id), 4);
  in.read(reinterpret_cast<char*>(&w), 8);
  in.read(reinterpret_cast<char*>(&h), 8);
  in.read(reinterpret_cast<char*>(&f), 8);
  EXPECT_TRUE(in.good());
  EXPECT_EQ(num_cameras, 1u);
  EXPECT_EQ(model_id, 2);  // SIMPLE_RADIAL
  *width = static_cast<int>(w);
  return f;
}

TEST(ExifIntrinsicsTest, SnowmikuPhone35mmEquivalentIsWithinTenPercent) {
  int reference_width = 0;
  const double reference_f = SnowmikuReferenceFocal(&reference_width);
  ASSERT_EQ(reference_width, 4032);
  for (const std::string image : {"snowmiku_plush/originals_fullres/20240212_003919.jpg",
                                  "snowmiku_plush/images_quarter/20240212_003919.jpg"}) {
    const ExifInfo exif = ReadDatasetExif(image);
    const cv::Size size = ImageSize(image);
    const double truth = reference_f * size.width / reference_width;
    std::optional<CameraIntrinsics> k = IntrinsicsFromExif(exif, size.width, size.height);
    ASSERT_TRUE(k.has_value()) << image;
    EXPECT_EQ(k->source, "exif-35mm");
    // The phone's "26 mm" is a rounded marketing figure: 8.6 % short here.
    EXPECT_LT(RelativeError(k->fx(), truth), 0.10) << image << ": " << k->fx() << " vs " << truth;
    ExifInfo no35 = exif;
    no35.focal_length_35mm.reset();
    std::optional<CameraIntrinsics> table = IntrinsicsFromExif(no35, size.width, size.height);
    ASSERT_TRUE(table.has_value());
    EXPECT_EQ(table->source, "sensor-table");
    EXPECT_LT(RelativeError(table->fx(), truth), 0.06) << image << ": " << table->fx() << " vs " << truth;
  }
}

TEST(ExifIntrinsicsTest, NothingUsableGivesNullopt) {
  EXPECT_FALSE(IntrinsicsFromExif(ExifInfo{}, 640, 480).has_value());
  ExifInfo focal_only;
  focal_only.focal_length_mm = 4.0;
  focal_only.make = "Nobody";
  focal_only.model = "Unknown 1";
  EXPECT_FALSE(IntrinsicsFromExif(focal_only, 640, 480).has_value());
  ExifInfo bad_unit = focal_only;
  bad_unit.focal_plane_x_resolution = 500;
  bad_unit.focal_plane_resolution_unit = 7;
  EXPECT_FALSE(IntrinsicsFromExif(bad_unit, 640, 480).has_value());
}

TEST(ExifIntrinsicsTest, PixelPitch) {
  CameraIntrinsics k = IntrinsicsFromPixelPitch(8.0, 3.45, 1440, 1080);
  EXPECT_EQ(k.source, "genicam");
  EXPECT_NEAR(k.fx(), 8000.0 / 3.45, 1e-9);
  EXPECT_EQ(k.fy(), k.fx());
  EXPECT_EQ(k.cx(), 720);
  EXPECT_EQ(k.cy(), 540);
}

TEST(ExifIntrinsicsTest, ExifForIntrinsicsRoundTripsThroughAJpeg) {
  for (const CameraIntrinsics& k :
       {Make("PINHOLE", {520.123, 520.123, 320, 240}), Make("PINHOLE", {3276.916, 3276.916, 2016, 1512}, 4032, 3024),
        Make("PINHOLE", {1234.5678, 1234.5678, 240, 320}, 480, 640), Make("OPENCV", {20.5, 20.5, 32, 24, 0, 0, 0, 0}, 64, 48)}) {
    SCOPED_TRACE(k.ParamsString());
    const ExifInfo exif = ExifForIntrinsics(k);
    EXPECT_EQ(*exif.make, "viewsphere");
    EXPECT_NE(exif.model->find(k.ParamsString()), std::string::npos);
    EXPECT_FALSE(exif.focal_length_35mm.has_value());
    // cm or inch: the two units COLMAP 3.8 reads.
    const int unit = *exif.focal_plane_resolution_unit;
    EXPECT_TRUE(unit == 2 || unit == 3) << unit;
    EXPECT_EQ(*exif.pixel_x_dimension, k.width);
    // FocalLength prints exactly with one decimal, as COLMAP reads it.
    const double tenths = *exif.focal_length_mm * 10;
    EXPECT_NEAR(tenths, std::round(tenths), 1e-9);
    EXPECT_GE(*exif.focal_length_mm, 0.1);

    cv::Mat image(k.height, k.width, CV_8UC3, cv::Scalar(40, 90, 200));
    std::vector<uint8_t> jpeg;
    ASSERT_TRUE(cv::imencode(".jpg", image, jpeg));
    ASSERT_TRUE(WriteExifToBuffer(exif, &jpeg, "roundtrip.jpg").ok());
    StatusOr<ExifInfo> back = ReadExifFromBuffer(jpeg, "roundtrip.jpg");
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    std::optional<CameraIntrinsics> read = IntrinsicsFromExif(*back, k.width, k.height);
    ASSERT_TRUE(read.has_value());
    EXPECT_EQ(read->source, "exif");
    EXPECT_LT(RelativeError(read->fx(), k.fx()), 1e-8) << read->fx();
    // COLMAP 3.8's formula on the printed values: FocalLength %.1f mm, the resolution as a rational.
    const double unit_mm = unit == 3 ? 10.0 : 25.4;
    const double colmap_focal = std::stod(cv::format("%.1f", *back->focal_length_mm)) /
                                (*back->pixel_x_dimension * unit_mm / *back->focal_plane_x_resolution) *
                                std::max(k.width, k.height);
    EXPECT_LT(RelativeError(colmap_focal, k.fx()), 1e-8) << colmap_focal;
  }
}

// --- Calibration files -----------------------------------------------------

class CalibrationFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/vs_calib_file_XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
};

TEST_F(CalibrationFileTest, SaveLoadRoundTripsExactly) {
  Calibration c;
  c.intrinsics = Make("OPENCV", {1000.0 / 3.0, 334.1234567891, 320.5, 239.25, -0.123456789012345, 0.01, 1e-5, -2e-5});
  c.intrinsics.source = "calibration";
  c.rms_reprojection_px = 0.2345678;
  c.num_views = 14;
  c.camera_uri = "aravis:Fake_1";
  c.board = "chessboard:9x6:25";
  const std::string path = dir_ + "/cam.json";
  ASSERT_TRUE(SaveCalibration(path, c).ok());
  StatusOr<Calibration> back = LoadCalibration(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->intrinsics.model, "OPENCV");
  EXPECT_EQ(back->intrinsics.params, c.intrinsics.params);  // bit-exact
  EXPECT_EQ(back->intrinsics.width, 640);
  EXPECT_EQ(back->intrinsics.source, "calibration");
  EXPECT_EQ(back->rms_reprojection_px, c.rms_reprojection_px);
  EXPECT_EQ(back->num_views, 14);
  EXPECT_EQ(back->camera_uri, "aravis:Fake_1");
  EXPECT_EQ(back->board, "chessboard:9x6:25");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST_F(CalibrationFileTest, ErrorsNameTheFileAndKeepTheOldOne) {
  StatusOr<Calibration> missing = LoadCalibration(dir_ + "/none.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find(dir_ + "/none.json"), std::string::npos);
  EXPECT_NE(missing.status().message().find("viewsphere calibrate"), std::string::npos);

  const std::string garbage = dir_ + "/garbage.json";
  std::ofstream(garbage) << "{ not json";
  StatusOr<Calibration> corrupt = LoadCalibration(garbage);
  ASSERT_FALSE(corrupt.ok());
  EXPECT_EQ(corrupt.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(corrupt.status().message().find(garbage), std::string::npos);

  const std::string wrong = dir_ + "/wrong.json";
  std::ofstream(wrong) << R"({"format": "viewsphere-calibration", "model": "PINHOLE", "width": 640, "height": 480,
                                "params": [500, 500, 320]})";
  StatusOr<Calibration> bad_params = LoadCalibration(wrong);
  ASSERT_FALSE(bad_params.ok());
  EXPECT_EQ(bad_params.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(bad_params.status().message().find("PINHOLE needs 4 values"), std::string::npos);

  std::ofstream(wrong) << R"({"format": "viewsphere-calibration", "model": "PINHOLE", "width": "wide",
                                "height": 480, "params": [500, 500, 320, 240]})";
  EXPECT_EQ(LoadCalibration(wrong).status().code(), StatusCode::kCorrupt);
  std::ofstream(wrong) << R"({"model": "PINHOLE"})";
  EXPECT_EQ(LoadCalibration(wrong).status().code(), StatusCode::kCorrupt);

  // A good file is not replaced by an invalid calibration.
  const std::string good = dir_ + "/good.json";
  Calibration c;
  c.intrinsics = Make("PINHOLE", {500, 500, 320, 240});
  ASSERT_TRUE(SaveCalibration(good, c).ok());
  Calibration invalid;
  invalid.intrinsics = Make("PINHOLE", {500, 500, 320});
  EXPECT_EQ(SaveCalibration(good, invalid).code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(LoadCalibration(good).ok());
  EXPECT_EQ(LoadCalibration(good)->intrinsics.params.size(), 4u);
  EXPECT_EQ(SaveCalibration(dir_ + "/no/such/dir/cam.json", c).code(), StatusCode::kIoError);
}

}  // namespace
}  // namespace viewsphere
