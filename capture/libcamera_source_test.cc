#include "capture/libcamera_source.h"

#include <gtest/gtest.h>

#include <libcamera/control_ids.h>
#include <libcamera/formats.h>
#include <libcamera/geometry.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace viewsphere {
namespace {

namespace lc = libcamera;

const std::string kKermit = VIEWSPHERE_SOURCE_DIR "/../shared/datasets/bundler_kermit/kermit000.jpg";

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(LibcameraEnumerationTest, ListsWhatLibcameraSeesAndNamesMissingCameras) {
  StatusOr<std::vector<DeviceInfo>> devices = EnumerateLibcameraCameras();
  ASSERT_TRUE(devices.ok()) << devices.status().ToString();
  for (const DeviceInfo& device : *devices) EXPECT_EQ(device.uri.rfind("libcamera:", 0), 0u);

  StatusOr<std::unique_ptr<FrameSource>> source = MakeBuiltinRegistry().Create("libcamera:foo");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  Status open = (*source)->Open();
  EXPECT_EQ(open.code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(open.message(), "libcamera found no camera 'foo'")) << open.message();
  EXPECT_TRUE(Contains(open.message(), "(" + std::to_string(devices->size()) + " camera")) << open.message();
  EXPECT_TRUE(Contains(open.message(), "libcamera-hello --list-cameras")) << open.message();
  EXPECT_EQ((*source)->state(), SourceState::kClosed);
  if (devices->empty()) {
    EXPECT_TRUE(Contains(open.message(), "0 cameras: none detected")) << open.message();
    // An index past the end is not found either.
    StatusOr<std::unique_ptr<FrameSource>> first = MakeBuiltinRegistry().Create("libcamera:0");
    ASSERT_TRUE(first.ok());
    EXPECT_EQ((*first)->Open().code(), StatusCode::kNotFound);
  }
}

TEST(LibcameraEnumerationTest, NotFoundListsAvailableCameras) {
  Status status = LibcameraCameraNotFound("imx999", {"/base/soc/i2c0mux/i2c@1/imx219@10", "usb-cam"});
  EXPECT_EQ(status.code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(status.message(), "'imx999'"));
  EXPECT_TRUE(Contains(status.message(), "2 cameras: /base/soc/i2c0mux/i2c@1/imx219@10, usb-cam"));
  EXPECT_TRUE(Contains(LibcameraCameraNotFound("x", {"only"}).message(), "1 camera: only"));
}

TEST(LibcameraBackendTest, RegistersAndParsesItsUri) {
  Backend backend = MakeLibcameraBackend();
  EXPECT_EQ(backend.scheme, "libcamera");
  EXPECT_TRUE(backend.built);
  EXPECT_TRUE(backend.capabilities & kCapLive);
  EXPECT_TRUE(backend.capabilities & kCapEnumerate);
  EXPECT_TRUE(backend.capabilities & kCapControls);
  EXPECT_TRUE(Contains(backend.description, "0.0.3"));
  EXPECT_EQ(backend.create("").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(backend.create("0?role=sideways").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(backend.create("0?colour=red").status().code(), StatusCode::kInvalidArgument);
  StatusOr<std::unique_ptr<FrameSource>> still = backend.create("0?role=still");
  ASSERT_TRUE(still.ok());
  EXPECT_EQ((*still)->Info().uri, "libcamera:0");
}

TEST(LibcameraMappingTest, PixelFormatsFollowDrmNaming) {
  // DRM's RGB888 stores B,G,R bytes: that is our BGR8.
  EXPECT_EQ(ToLibcameraPixelFormat(PixelFormat::kBGR8), lc::formats::RGB888);
  EXPECT_EQ(ToLibcameraPixelFormat(PixelFormat::kRGB8), lc::formats::BGR888);
  EXPECT_EQ(ToLibcameraPixelFormat(PixelFormat::kYUYV), lc::formats::YUYV);
  EXPECT_EQ(ToLibcameraPixelFormat(PixelFormat::kMJPEG), lc::formats::MJPEG);
  EXPECT_EQ(ToLibcameraPixelFormat(PixelFormat::kGray8), lc::formats::R8);
  EXPECT_EQ(ToLibcameraPixelFormat(PixelFormat::kBayerRG8), lc::formats::SRGGB8);
  EXPECT_EQ(ToLibcameraPixelFormat(PixelFormat::kBayerBG8), lc::formats::SBGGR8);
  EXPECT_FALSE(ToLibcameraPixelFormat(PixelFormat::kAny));
  EXPECT_FALSE(ToLibcameraPixelFormat(PixelFormat::kGray16));
  for (PixelFormat format : {PixelFormat::kGray8, PixelFormat::kRGB8, PixelFormat::kBGR8, PixelFormat::kYUYV,
                             PixelFormat::kMJPEG, PixelFormat::kBayerRG8, PixelFormat::kBayerGR8,
                             PixelFormat::kBayerGB8, PixelFormat::kBayerBG8}) {
    std::optional<lc::PixelFormat> theirs = ToLibcameraPixelFormat(format);
    ASSERT_TRUE(theirs) << PixelFormatName(format);
    EXPECT_EQ(FromLibcameraPixelFormat(*theirs), format) << PixelFormatName(format);
  }
  EXPECT_FALSE(FromLibcameraPixelFormat(lc::formats::NV12));
  EXPECT_FALSE(FromLibcameraPixelFormat(lc::formats::SRGGB10_CSI2P));
}

TEST(LibcameraMappingTest, StreamConfigRoundTrip) {
  const std::map<lc::PixelFormat, std::vector<lc::SizeRange>> offered = {
      {lc::formats::NV12, {lc::SizeRange(lc::Size(64, 64), lc::Size(4056, 3040))}},
      {lc::formats::YUYV, {lc::SizeRange(lc::Size(64, 64), lc::Size(1920, 1080))}},
      {lc::formats::BGR888, {lc::SizeRange(lc::Size(64, 64), lc::Size(4056, 3040))}},
  };
  lc::StreamConfiguration stream{lc::StreamFormats(offered)};
  stream.pixelFormat = lc::formats::NV12;  // the camera's proposal, which we cannot convert
  stream.size = lc::Size(1280, 720);
  stream.bufferCount = 4;

  StreamConfig any;  // size 0 and kAny: keep the proposal's size, pick a convertible format
  any.buffer_count = 6;
  ASSERT_TRUE(ApplyStreamConfig(any, &stream).ok());
  EXPECT_EQ(stream.size, lc::Size(1280, 720));
  EXPECT_EQ(stream.pixelFormat, lc::formats::BGR888);  // RGB8: the first convertible format offered
  EXPECT_EQ(stream.bufferCount, 6u);

  StreamConfig asked;
  asked.width = 1920;
  asked.height = 1080;
  asked.pixel_format = PixelFormat::kYUYV;
  asked.buffer_count = 3;
  ASSERT_TRUE(ApplyStreamConfig(asked, &stream).ok());
  EXPECT_EQ(stream.size, lc::Size(1920, 1080));
  EXPECT_EQ(stream.pixelFormat, lc::formats::YUYV);

  StreamConfig back;
  ReadStreamConfig(stream, &back);
  EXPECT_EQ(back.width, 1920);
  EXPECT_EQ(back.height, 1080);
  EXPECT_EQ(back.pixel_format, PixelFormat::kYUYV);
  EXPECT_EQ(back.buffer_count, 3);

  StreamConfig mono16;
  mono16.pixel_format = PixelFormat::kGray16;
  Status status = ApplyStreamConfig(mono16, &stream);
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_TRUE(Contains(status.message(), "Mono16"));
}

TEST(LibcameraMappingTest, ValidateStatusBecomesConfigStatusWithMessage) {
  StreamConfig requested;
  requested.width = 4000;
  requested.height = 3000;
  requested.pixel_format = PixelFormat::kBGR8;
  StreamConfig result = requested;
  std::string message;
  EXPECT_EQ(MapValidateStatus(lc::CameraConfiguration::Valid, requested, result, &message), ConfigStatus::kValid);

  result.width = 3280;
  result.height = 2464;
  result.pixel_format = PixelFormat::kYUYV;
  result.buffer_count = 6;
  EXPECT_EQ(MapValidateStatus(lc::CameraConfiguration::Adjusted, requested, result, &message),
            ConfigStatus::kAdjusted);
  EXPECT_TRUE(Contains(message, "size 4000x3000 -> 3280x2464")) << message;
  EXPECT_TRUE(Contains(message, "pixel format BGR8 -> YUYV")) << message;
  EXPECT_TRUE(Contains(message, "buffer_count 4 -> 6")) << message;

  EXPECT_EQ(MapValidateStatus(lc::CameraConfiguration::Invalid, requested, result, &message),
            ConfigStatus::kInvalid);
  EXPECT_TRUE(Contains(message, "rejected")) << message;
  EXPECT_TRUE(Contains(message, "4000x3000")) << message;
}

TEST(LibcameraMappingTest, ControlsConvertUnits) {
  lc::ControlList list(lc::controls::controls);
  ASSERT_TRUE(ToLibcameraControl(ControlId::kExposureUs, 10000.0, &list).ok());
  ASSERT_TRUE(ToLibcameraControl(ControlId::kAutoExposure, false, &list).ok());
  ASSERT_TRUE(ToLibcameraControl(ControlId::kGainDb, 6.0, &list).ok());
  ASSERT_TRUE(ToLibcameraControl(ControlId::kFocus, 2.5, &list).ok());
  ASSERT_TRUE(ToLibcameraControl(ControlId::kAutoFocus, true, &list).ok());
  ASSERT_TRUE(ToLibcameraControl(ControlId::kWhiteBalanceK, int64_t{5600}, &list).ok());
  ASSERT_TRUE(ToLibcameraControl(ControlId::kAutoWhiteBalance, false, &list).ok());
  ASSERT_TRUE(ToLibcameraControl(ControlId::kFrameRate, 30.0, &list).ok());

  EXPECT_EQ(list.get(lc::controls::ExposureTime), 10000);
  EXPECT_EQ(list.get(lc::controls::AeEnable), false);
  ASSERT_TRUE(list.get(lc::controls::AnalogueGain));
  EXPECT_NEAR(*list.get(lc::controls::AnalogueGain), 1.9953, 1e-3);  // 6 dB
  EXPECT_FLOAT_EQ(*list.get(lc::controls::LensPosition), 2.5f);
  EXPECT_EQ(list.get(lc::controls::AfMode), static_cast<int32_t>(lc::controls::AfModeContinuous));
  EXPECT_EQ(list.get(lc::controls::ColourTemperature), 5600);
  EXPECT_EQ(list.get(lc::controls::AwbEnable), false);
  auto limits = list.get(lc::controls::FrameDurationLimits);
  ASSERT_TRUE(limits);
  EXPECT_EQ((*limits)[0], 33333);
  EXPECT_EQ((*limits)[1], 33333);

  // Back into our units.
  EXPECT_DOUBLE_EQ(std::get<double>(*FromLibcameraControls(ControlId::kExposureUs, list)), 10000.0);
  EXPECT_FALSE(std::get<bool>(*FromLibcameraControls(ControlId::kAutoExposure, list)));
  EXPECT_NEAR(std::get<double>(*FromLibcameraControls(ControlId::kGainDb, list)), 6.0, 1e-4);
  EXPECT_TRUE(std::get<bool>(*FromLibcameraControls(ControlId::kAutoFocus, list)));
  EXPECT_DOUBLE_EQ(std::get<double>(*FromLibcameraControls(ControlId::kWhiteBalanceK, list)), 5600.0);
  EXPECT_NEAR(std::get<double>(*FromLibcameraControls(ControlId::kFrameRate, list)), 30.0, 1e-3);
  lc::ControlList empty(lc::controls::controls);
  EXPECT_FALSE(FromLibcameraControls(ControlId::kExposureUs, empty));
  lc::ControlList metadata(lc::controls::controls);
  metadata.set(lc::controls::FrameDuration, int64_t{40000});  // what a completed request reports
  EXPECT_NEAR(std::get<double>(*FromLibcameraControls(ControlId::kFrameRate, metadata)), 25.0, 1e-9);

  ASSERT_TRUE(ToLibcameraControl(ControlId::kAutoFocus, false, &list).ok());
  EXPECT_EQ(list.get(lc::controls::AfMode), static_cast<int32_t>(lc::controls::AfModeManual));

  EXPECT_EQ(ToLibcameraControl(ControlId::kExposureUs, std::string("fast"), &list).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(ToLibcameraControl(ControlId::kExposureUs, -5.0, &list).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ToLibcameraControl(ControlId::kAutoExposure, 3.0, &list).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ToLibcameraControl(ControlId::kWidth, int64_t{640}, &list).code(), StatusCode::kUnsupported);
  EXPECT_EQ(LibcameraControlFor(ControlId::kWidth), nullptr);
  EXPECT_EQ(LibcameraControlFor(ControlId::kExposureUs), &lc::controls::ExposureTime);
}

TEST(LibcameraMappingTest, ControlInfoInOurUnits) {
  std::optional<ControlInfo> exposure = FromLibcameraControlInfo(
      ControlId::kExposureUs, lc::ControlInfo(int32_t{100}, int32_t{200000}, int32_t{20000}));
  ASSERT_TRUE(exposure);
  EXPECT_DOUBLE_EQ(std::get<double>(exposure->min), 100.0);
  EXPECT_DOUBLE_EQ(std::get<double>(exposure->max), 200000.0);
  EXPECT_DOUBLE_EQ(std::get<double>(exposure->default_value), 20000.0);

  std::optional<ControlInfo> gain =
      FromLibcameraControlInfo(ControlId::kGainDb, lc::ControlInfo(1.0f, 16.0f, 1.0f));
  ASSERT_TRUE(gain);
  EXPECT_NEAR(std::get<double>(gain->min), 0.0, 1e-9);
  EXPECT_NEAR(std::get<double>(gain->max), 24.082, 1e-3);

  std::optional<ControlInfo> rate = FromLibcameraControlInfo(
      ControlId::kFrameRate, lc::ControlInfo(int64_t{33333}, int64_t{1000000}, int64_t{33333}));
  ASSERT_TRUE(rate);
  EXPECT_NEAR(std::get<double>(rate->min), 1.0, 1e-9);
  EXPECT_NEAR(std::get<double>(rate->max), 30.0, 1e-3);

  std::optional<ControlInfo> af = FromLibcameraControlInfo(
      ControlId::kAutoFocus, lc::ControlInfo(int32_t{0}, int32_t{2}, int32_t{lc::controls::AfModeManual}));
  ASSERT_TRUE(af);
  EXPECT_FALSE(std::get<bool>(af->default_value));
}

class LibcameraConvertTest : public ::testing::Test {
 protected:
  void SetUp() override {
    cv::Mat kermit = cv::imread(kKermit, cv::IMREAD_COLOR);
    ASSERT_FALSE(kermit.empty()) << "dataset missing: " << kKermit;
    cv::resize(kermit, bgr_, cv::Size(64, 48), 0, 0, cv::INTER_AREA);
  }
  // Copies `rows` into a buffer with `stride` bytes per row (padding like a driver's).
  static std::vector<uint8_t> Padded(const cv::Mat& rows, int stride) {
    std::vector<uint8_t> buffer(static_cast<size_t>(stride) * rows.rows, 0xAB);
    const size_t row_bytes = rows.cols * rows.elemSize();
    for (int y = 0; y < rows.rows; ++y) std::memcpy(buffer.data() + y * stride, rows.ptr(y), row_bytes);
    return buffer;
  }
  static double MeanError(const cv::Mat& a, const cv::Mat& b) {
    return cv::norm(a, b, cv::NORM_L1) / static_cast<double>(a.total() * a.channels());
  }
  cv::Mat bgr_;
};

TEST_F(LibcameraConvertTest, PackedRgbAndMonoWithStride) {
  const int stride = 64 * 3 + 32;
  cv::Mat out(48, 64, CV_8UC3);
  std::vector<uint8_t> bgr_bytes = Padded(bgr_, stride);  // libcamera RGB888
  ASSERT_TRUE(ConvertLibcameraFrame(PixelFormat::kBGR8, bgr_bytes.data(), bgr_bytes.size(), 64, 48, stride, &out).ok());
  EXPECT_EQ(cv::norm(out, bgr_, cv::NORM_INF), 0.0);

  cv::Mat rgb;
  cv::cvtColor(bgr_, rgb, cv::COLOR_BGR2RGB);
  std::vector<uint8_t> rgb_bytes = Padded(rgb, stride);  // libcamera BGR888
  ASSERT_TRUE(ConvertLibcameraFrame(PixelFormat::kRGB8, rgb_bytes.data(), rgb_bytes.size(), 64, 48, stride, &out).ok());
  EXPECT_EQ(cv::norm(out, bgr_, cv::NORM_INF), 0.0);

  cv::Mat grey;
  cv::cvtColor(bgr_, grey, cv::COLOR_BGR2GRAY);
  std::vector<uint8_t> grey_bytes = Padded(grey, 80);
  cv::Mat mono(48, 64, CV_8UC1);
  ASSERT_TRUE(ConvertLibcameraFrame(PixelFormat::kGray8, grey_bytes.data(), grey_bytes.size(), 64, 48, 80, &mono).ok());
  EXPECT_EQ(cv::norm(mono, grey, cv::NORM_INF), 0.0);

  Status short_buffer = ConvertLibcameraFrame(PixelFormat::kBGR8, bgr_bytes.data(), 100, 64, 48, stride, &out);
  EXPECT_EQ(short_buffer.code(), StatusCode::kCorrupt);
}

TEST_F(LibcameraConvertTest, YuyvAndMjpeg) {
  // Pack YUYV from OpenCV's own I420 conversion (the BT.601 video range its
  // YUV2BGR_YUYV inverts), taking each pixel pair's chroma from I420's planes.
  cv::Mat i420;
  cv::cvtColor(bgr_, i420, cv::COLOR_BGR2YUV_I420);  // 72 rows: Y (48), then U and V (12 each)
  const uchar* y_plane = i420.data;
  const uchar* u_plane = y_plane + 64 * 48;
  const uchar* v_plane = u_plane + 32 * 24;
  cv::Mat yuyv(48, 64, CV_8UC2);
  for (int y = 0; y < 48; ++y) {
    for (int x = 0; x < 64; x += 2) {
      const int chroma = (y / 2) * 32 + x / 2;
      yuyv.at<cv::Vec2b>(y, x) = cv::Vec2b(y_plane[y * 64 + x], u_plane[chroma]);
      yuyv.at<cv::Vec2b>(y, x + 1) = cv::Vec2b(y_plane[y * 64 + x + 1], v_plane[chroma]);
    }
  }
  std::vector<uint8_t> bytes = Padded(yuyv, 160);
  cv::Mat out(48, 64, CV_8UC3);
  ASSERT_TRUE(ConvertLibcameraFrame(PixelFormat::kYUYV, bytes.data(), bytes.size(), 64, 48, 160, &out).ok());
  EXPECT_LT(MeanError(out, bgr_), 5.0);

  std::vector<uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", bgr_, jpeg, {cv::IMWRITE_JPEG_QUALITY, 95}));
  const uchar* target = out.data;
  ASSERT_TRUE(ConvertLibcameraFrame(PixelFormat::kMJPEG, jpeg.data(), jpeg.size(), 64, 48, 0, &out).ok());
  EXPECT_EQ(out.data, target);  // decoded in place
  EXPECT_LT(MeanError(out, bgr_), 6.0);
  jpeg.resize(40);  // fails in the header: must not pass off the buffer's old pixels as a frame
  EXPECT_EQ(ConvertLibcameraFrame(PixelFormat::kMJPEG, jpeg.data(), jpeg.size(), 64, 48, 0, &out).code(),
            StatusCode::kCorrupt);
}

TEST_F(LibcameraConvertTest, BayerPatternsDemosaicToTheRightColours) {
  // A flat orange patch: any pattern mix-up swaps red and blue or puts green there.
  const cv::Vec3b colour(30, 110, 220);  // B, G, R
  struct Case {
    PixelFormat format;
    const char* layout;  // colours of the 2x2 tile, row-major
  };
  for (const Case& c : {Case{PixelFormat::kBayerRG8, "RGGB"}, Case{PixelFormat::kBayerGR8, "GRBG"},
                        Case{PixelFormat::kBayerGB8, "GBRG"}, Case{PixelFormat::kBayerBG8, "BGGR"}}) {
    cv::Mat mosaic(16, 16, CV_8UC1);
    for (int y = 0; y < 16; ++y) {
      for (int x = 0; x < 16; ++x) {
        const char at = c.layout[(y % 2) * 2 + (x % 2)];
        mosaic.at<uchar>(y, x) = at == 'B' ? colour[0] : at == 'G' ? colour[1] : colour[2];
      }
    }
    cv::Mat out(16, 16, CV_8UC3);
    ASSERT_TRUE(ConvertLibcameraFrame(c.format, mosaic.data, mosaic.total(), 16, 16, 16, &out).ok());
    const cv::Vec3b centre = out.at<cv::Vec3b>(8, 8);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(centre[ch], colour[ch], 3) << c.layout << " channel " << ch;
  }
}

}  // namespace
}  // namespace viewsphere
