#include "capture/exif.h"

#include <cstdio>
#include <exiv2/exiv2.hpp>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace viewsphere {
namespace {

std::vector<uint8_t> EncodeTestJpeg() {
  cv::Mat image(48, 64, CV_8UC3, cv::Scalar(10, 120, 200));
  std::vector<uint8_t> jpeg;
  EXPECT_TRUE(cv::imencode(".jpg", image, jpeg));
  return jpeg;
}

TEST(ExifTest, RoundTripKeepsExactValues) {
  std::vector<uint8_t> jpeg = EncodeTestJpeg();
  ExifInfo in;
  in.make = "viewsphere";
  in.model = "synthetic";
  in.focal_length_mm = 4.123456;
  in.focal_plane_x_resolution = 1234.5678;
  in.focal_plane_y_resolution = 1234.5678;
  in.focal_plane_resolution_unit = 4;
  in.subject_distance_m = 0.4567;
  in.datetime_original = "2026:12:12 10:11:12";
  in.pixel_x_dimension = 64;
  in.pixel_y_dimension = 48;
  ASSERT_TRUE(WriteExifToBuffer(in, &jpeg, "test.jpg").ok());
  StatusOr<ExifInfo> out = ReadExifFromBuffer(jpeg, "test.jpg");
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_EQ(*out->make, "viewsphere");
  EXPECT_EQ(*out->model, "synthetic");
  EXPECT_NEAR(*out->focal_length_mm, 4.123456, 1e-6);
  EXPECT_NEAR(*out->focal_plane_x_resolution, 1234.5678, 1e-5);
  EXPECT_EQ(*out->focal_plane_resolution_unit, 4);
  EXPECT_NEAR(*out->subject_distance_m, 0.4567, 1e-6);
  EXPECT_EQ(*out->datetime_original, "2026:12:12 10:11:12");
  EXPECT_EQ(*out->pixel_x_dimension, 64);
  EXPECT_FALSE(out->focal_length_35mm.has_value());  // never written unless asked
  // The tagged buffer is still a decodable JPEG.
  cv::Mat decoded = cv::imdecode(jpeg, cv::IMREAD_COLOR);
  EXPECT_EQ(decoded.cols, 64);
  EXPECT_DOUBLE_EQ(*out->FocalPlaneUnitMm(), 1.0);
}

TEST(ExifTest, LargeRationalsReadBackPositive) {
  std::vector<uint8_t> jpeg = EncodeTestJpeg();
  ExifInfo in;
  in.focal_plane_x_resolution = 3703.7;  // numerator above 2^31 at a 1e6 denominator
  ASSERT_TRUE(WriteExifToBuffer(in, &jpeg, "big.jpg").ok());
  StatusOr<ExifInfo> out = ReadExifFromBuffer(jpeg, "big.jpg");
  ASSERT_TRUE(out.ok());
  ASSERT_TRUE(out->focal_plane_x_resolution.has_value());
  EXPECT_NEAR(*out->focal_plane_x_resolution, 3703.7, 1e-4);
}

TEST(ExifTest, ImageWithoutExifGivesEmptyInfo) {
  StatusOr<ExifInfo> out = ReadExifFromBuffer(EncodeTestJpeg(), "plain.jpg");
  ASSERT_TRUE(out.ok());
  EXPECT_TRUE(out->empty());
}

TEST(ExifTest, NonImageFileIsCorruptAndNamed) {
  std::string path = ::testing::TempDir() + "/not_an_image.jpg";
  std::ofstream(path) << "hello, this is text";
  StatusOr<ExifInfo> out = ReadExif(path);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(out.status().message().find("not_an_image.jpg"), std::string::npos);
  std::remove(path.c_str());
}

// Issue 13 item 5: a JPEG whose Canon maker note makes Exiv2 0.27 throw
// std::out_of_range, which is no Exiv2::AnyError (written by
// tests/fuzz/make_seeds.cc, which explains the bytes).
const char kOutOfRangeJpeg[] =
    VIEWSPHERE_SOURCE_DIR "/fixtures/fuzz/exif/regressions/exiv2_canon_afinfo_out_of_range.jpg";

std::vector<uint8_t> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << "cannot read " << path;
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(ExifTest, TheOutOfRangeFixtureMakesExiv2ThrowAStdException) {
  const std::vector<uint8_t> jpeg = ReadBytes(kOutOfRangeJpeg);
  ASSERT_FALSE(jpeg.empty());
  std::string thrown = "nothing";
  try {
    Exiv2::Image::AutoPtr image = Exiv2::ImageFactory::open(jpeg.data(), static_cast<long>(jpeg.size()));
    image->readMetadata();
  } catch (const Exiv2::AnyError& e) {
    thrown = std::string("Exiv2::AnyError: ") + e.what();
  } catch (const std::out_of_range& e) {
    thrown = "std::out_of_range";
  }
  EXPECT_EQ(thrown, "std::out_of_range");
}

TEST(ExifTest, AStdExceptionInsideExiv2IsACorruptFileNamed) {
  StatusOr<ExifInfo> from_buffer = ReadExifFromBuffer(ReadBytes(kOutOfRangeJpeg), "hostile.jpg");
  ASSERT_FALSE(from_buffer.ok());
  EXPECT_EQ(from_buffer.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(from_buffer.status().message().find("cannot read EXIF of hostile.jpg"), std::string::npos)
      << from_buffer.status().message();
  StatusOr<ExifInfo> from_file = ReadExif(kOutOfRangeJpeg);
  ASSERT_FALSE(from_file.ok());
  EXPECT_EQ(from_file.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(from_file.status().message().find("exiv2_canon_afinfo_out_of_range.jpg"), std::string::npos)
      << from_file.status().message();
}

}  // namespace
}  // namespace viewsphere
