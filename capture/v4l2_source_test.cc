#include "capture/v4l2_source.h"

#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/v4l2_fake_device.h"

namespace viewsphere {
namespace {

using std::chrono::milliseconds;

constexpr const char* kDevicePath = "/dev/video0";

StreamConfig MakeConfig(int width, int height, PixelFormat format, double fps, int buffers = 4) {
  StreamConfig config;
  config.width = width;
  config.height = height;
  config.pixel_format = format;
  config.frame_rate = fps;
  config.buffer_count = buffers;
  return config;
}

// Mean and largest absolute difference over all channels.
void CompareImages(const cv::Mat& actual, const cv::Mat& expected, double* mean_abs, double* max_abs) {
  ASSERT_EQ(actual.size(), expected.size());
  ASSERT_EQ(actual.type(), expected.type());
  cv::Mat diff;
  cv::absdiff(actual, expected, diff);
  cv::Scalar mean = cv::mean(diff);
  *mean_abs = (mean[0] + mean[1] + mean[2]) / 3.0;
  cv::minMaxLoc(diff.reshape(1), nullptr, max_abs);
}

class V4l2SourceTest : public ::testing::Test {
 protected:
  std::shared_ptr<FakeV4l2Device> AddDevice(FakeV4l2Device::Options options = {},
                                            const std::string& path = kDevicePath) {
    auto device = std::make_shared<FakeV4l2Device>(std::move(options));
    syscalls_->AddDevice(path, device);
    return device;
  }

  std::unique_ptr<V4l2Source> MakeSource(const std::string& path = kDevicePath) {
    V4l2Source::Options options;
    options.device_path = path;
    options.syscalls = syscalls_;
    options.poll_timeout_ms = 20;
    return std::make_unique<V4l2Source>(options);
  }

  // Opens, configures (expecting `expected`) and starts `source`.
  void StartStream(V4l2Source* source, StreamConfig* config, ConfigStatus expected = ConfigStatus::kValid) {
    ASSERT_TRUE(source->Open().ok());
    std::string message;
    ASSERT_EQ(source->Configure(config, &message), expected) << message;
    Status start = source->Start();
    ASSERT_TRUE(start.ok()) << start.ToString();
  }

  // The next `count` frames, detached from the pool (cloned, lease released)
  // so that keeping them does not starve the source of buffers.
  std::vector<Frame> Collect(V4l2Source* source, int count) {
    std::vector<Frame> frames;
    for (int i = 0; i < count; ++i) {
      Frame frame;
      Status status = source->Next(&frame, milliseconds(2000));
      EXPECT_TRUE(status.ok()) << status.ToString();
      if (!status.ok()) break;
      frame.image = frame.image.clone();
      frame.lease.reset();
      frames.push_back(std::move(frame));
    }
    return frames;
  }

  std::shared_ptr<FakeV4l2Syscalls> syscalls_ = std::make_shared<FakeV4l2Syscalls>();
};

// Each frame shows the fake's pattern for its own sequence number.
void ExpectPatternFrames(const std::vector<Frame>& frames, cv::Size size, PixelFormat format, double max_mean_abs,
                         double max_abs) {
  for (const Frame& frame : frames) {
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    ASSERT_EQ(frame.image.size(), size);
    EXPECT_EQ(frame.source_format, format);
    EXPECT_EQ(frame.copies, 1);
    EXPECT_EQ(FakeV4l2Device::ReadFrameNumber(frame.image), static_cast<int64_t>(frame.sequence));
    double mean_abs = 0, largest = 0;
    CompareImages(frame.image, FakeV4l2Device::Pattern(size, frame.sequence), &mean_abs, &largest);
    EXPECT_LE(mean_abs, max_mean_abs) << "frame " << frame.sequence;
    EXPECT_LE(largest, max_abs) << "frame " << frame.sequence;
  }
}

// What cv::imdecode makes of the JPEG the fake sends for frame `number` (it
// encodes Pattern with cv::imencode at its default quality): the source's MJPEG
// path must reproduce it bit for bit.
cv::Mat DecodedFakeJpeg(cv::Size size, uint64_t number) {
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", FakeV4l2Device::Pattern(size, number), jpeg,
               {cv::IMWRITE_JPEG_QUALITY, FakeV4l2Device::Options().jpeg_quality});
  return cv::imdecode(jpeg, cv::IMREAD_COLOR);
}

// MJPEG frames of the default fake: exactly the reference decode of the same
// bytes, and the pattern to within JPEG's loss at quality 90 (measured: mean
// 1.05 at 640x480, 2.04 at 320x240; largest 163 and 169, ringing at colour
// edges, so the exact comparison is the tight one).
void ExpectMjpegFrames(const std::vector<Frame>& frames, cv::Size size) {
  ExpectPatternFrames(frames, size, PixelFormat::kMJPEG, 3.0, 180.0);
  for (const Frame& frame : frames)
    EXPECT_EQ(cv::norm(frame.image, DecodedFakeJpeg(size, frame.sequence), cv::NORM_INF), 0.0)
        << "frame " << frame.sequence;
}

TEST_F(V4l2SourceTest, MjpegFramesDecodeToThePattern) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(640, 480, PixelFormat::kMJPEG, 60);
  StartStream(source.get(), &config);
  EXPECT_EQ(device->fourcc(), V4L2_PIX_FMT_MJPEG);
  EXPECT_EQ(device->size(), cv::Size(640, 480));
  std::vector<Frame> frames = Collect(source.get(), 4);
  ASSERT_EQ(frames.size(), 4u);
  ExpectMjpegFrames(frames, {640, 480});
  source->Close();
}

TEST_F(V4l2SourceTest, YuyvFramesConvertToThePattern) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kYUYV, 60);
  StartStream(source.get(), &config);
  EXPECT_EQ(device->fourcc(), V4L2_PIX_FMT_YUYV);
  std::vector<Frame> frames = Collect(source.get(), 4);
  ASSERT_EQ(frames.size(), 4u);
  // Limited-range BT.601 round trip: rounding only (measured: mean 0.125, max 1).
  ExpectPatternFrames(frames, {320, 240}, PixelFormat::kYUYV, 0.5, 2.0);
  // And exactly OpenCV's conversion of the same wire bytes.
  for (const Frame& frame : frames) {
    cv::Mat reference;
    cv::cvtColor(FakeV4l2Device::WirePixels(V4L2_PIX_FMT_YUYV, {320, 240}, frame.sequence), reference,
                 cv::COLOR_YUV2BGR_YUYV);
    EXPECT_EQ(cv::norm(frame.image, reference, cv::NORM_INF), 0.0) << "frame " << frame.sequence;
  }
}

TEST_F(V4l2SourceTest, Rgb24FramesArriveExactly) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kRGB8, 60);
  StartStream(source.get(), &config);
  EXPECT_EQ(device->fourcc(), V4L2_PIX_FMT_RGB24);
  std::vector<Frame> frames = Collect(source.get(), 4);
  ASSERT_EQ(frames.size(), 4u);
  ExpectPatternFrames(frames, {320, 240}, PixelFormat::kRGB8, 0.0, 0.0);
}

// Each format is converted straight into the pool's buffers: a frame's pixels
// are shared with its pool slot (reference count 2) and the same few buffers
// come back round.
TEST_F(V4l2SourceTest, FramesAreConvertedIntoPooledBuffers) {
  AddDevice();
  for (PixelFormat format : {PixelFormat::kMJPEG, PixelFormat::kYUYV, PixelFormat::kRGB8}) {
    auto source = MakeSource();
    StreamConfig config = MakeConfig(320, 240, format, 60, /*buffers=*/3);
    StartStream(source.get(), &config);
    std::set<const uint8_t*> addresses;
    for (int i = 0; i < 10; ++i) {
      Frame frame;
      ASSERT_TRUE(source->Next(&frame, milliseconds(2000)).ok());
      EXPECT_EQ(frame.copies, 1);
      ASSERT_NE(frame.image.u, nullptr);
      EXPECT_EQ(frame.image.u->refcount, 2) << PixelFormatName(format);
      EXPECT_GT(frame.lease.use_count(), 0);
      addresses.insert(frame.image.data);
    }
    EXPECT_LE(addresses.size(), 3u) << PixelFormatName(format);
  }
}

TEST_F(V4l2SourceTest, AnyFormatFollowsTheDocumentedOrder) {
  AddDevice();
  auto source = MakeSource();
  ASSERT_TRUE(source->Open().ok());
  struct Case {
    cv::Size size;
    PixelFormat expected;
  };
  // Up to 640x480 uncompressed first (RGB24 before YUYV); above it MJPEG; a
  // format offering the size beats a preferred one that does not (RGB24 has
  // only 320x240, so 640x480 goes to YUYV).
  for (const Case& c : {Case{{320, 240}, PixelFormat::kRGB8}, Case{{640, 480}, PixelFormat::kYUYV},
                        Case{{1280, 720}, PixelFormat::kMJPEG}}) {
    StreamConfig config = MakeConfig(c.size.width, c.size.height, PixelFormat::kAny, 0);
    std::string message;
    EXPECT_EQ(source->Configure(&config, &message), ConfigStatus::kValid) << message;
    EXPECT_EQ(config.pixel_format, c.expected) << c.size;
    EXPECT_EQ(cv::Size(config.width, config.height), c.size);
  }
  EXPECT_EQ(V4l2FormatPreference(1280, 720).front(), PixelFormat::kMJPEG);
  EXPECT_EQ(V4l2FormatPreference(640, 480).front(), PixelFormat::kRGB8);
}

TEST_F(V4l2SourceTest, AnyFormatPrefersNativeOverEmulatedAndStreams) {
  FakeV4l2Device::Options options;
  FakeV4l2Format rgb;  // what libv4l2 adds in front of a YUYV-only camera
  rgb.fourcc = V4L2_PIX_FMT_RGB24;
  rgb.sizes = {{320, 240}};
  rgb.frame_rates = {60};
  rgb.emulated = true;
  FakeV4l2Format yuyv;
  yuyv.fourcc = V4L2_PIX_FMT_YUYV;
  yuyv.sizes = {{320, 240}};
  yuyv.frame_rates = {60};
  options.formats = {rgb, yuyv};
  auto device = AddDevice(options);
  auto source = MakeSource();
  // Size 0x0: the device's current size (320x240).
  StreamConfig config = MakeConfig(0, 0, PixelFormat::kAny, 0);
  StartStream(source.get(), &config);
  EXPECT_EQ(config.pixel_format, PixelFormat::kYUYV);
  EXPECT_EQ(cv::Size(config.width, config.height), cv::Size(320, 240));
  EXPECT_DOUBLE_EQ(config.frame_rate, 60.0);
  EXPECT_EQ(device->fourcc(), V4L2_PIX_FMT_YUYV);
  ExpectPatternFrames(Collect(source.get(), 2), {320, 240}, PixelFormat::kYUYV, 0.5, 2.0);
}

TEST_F(V4l2SourceTest, UnofferedSizeIsAdjustedToTheNearest) {
  AddDevice();
  auto source = MakeSource();
  ASSERT_TRUE(source->Open().ok());
  StreamConfig config = MakeConfig(1000, 700, PixelFormat::kMJPEG, 0);
  std::string message;
  EXPECT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_EQ(config.width, 1280);
  EXPECT_EQ(config.height, 720);
  EXPECT_NE(message.find("1000x700"), std::string::npos) << message;
  EXPECT_NE(message.find("1280x720"), std::string::npos) << message;

  // A pixel format the device lacks is replaced, and said so.
  config = MakeConfig(320, 240, PixelFormat::kGray8, 0);
  EXPECT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_EQ(config.pixel_format, PixelFormat::kRGB8);
  EXPECT_NE(message.find("Mono8"), std::string::npos) << message;
}

TEST_F(V4l2SourceTest, SizeTheDriverChangesIsReported) {
  FakeV4l2Device::Options options;
  options.forced_size = {640, 480};
  auto device = AddDevice(options);
  auto source = MakeSource();
  StreamConfig config = MakeConfig(1280, 720, PixelFormat::kMJPEG, 30);
  std::string message;
  ASSERT_TRUE(source->Open().ok());
  ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_NE(message.find("the driver set 640x480 instead of 1280x720"), std::string::npos) << message;
  EXPECT_EQ(cv::Size(config.width, config.height), cv::Size(640, 480));
  ASSERT_TRUE(source->Start().ok());
  std::vector<Frame> frames = Collect(source.get(), 2);
  ASSERT_EQ(frames.size(), 2u);
  ExpectMjpegFrames(frames, {640, 480});
}

TEST_F(V4l2SourceTest, StepwiseSizesSnapToTheStep) {
  FakeV4l2Device::Options options;
  FakeV4l2Format bgr;
  bgr.fourcc = V4L2_PIX_FMT_BGR24;
  bgr.min_size = {64, 48};
  bgr.max_size = {800, 600};
  bgr.step = {16, 8};
  bgr.frame_rates = {60};
  options.formats = {bgr};
  auto device = AddDevice(options);
  auto source = MakeSource();
  StreamConfig config = MakeConfig(333, 250, PixelFormat::kBGR8, 0);
  StartStream(source.get(), &config, ConfigStatus::kAdjusted);
  // 64 + 17 * 16 = 336, 48 + 25 * 8 = 248.
  EXPECT_EQ(cv::Size(config.width, config.height), cv::Size(336, 248));
  EXPECT_EQ(device->size(), cv::Size(336, 248));
  std::vector<Frame> frames = Collect(source.get(), 2);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].image.size(), cv::Size(336, 248));
  EXPECT_EQ(FakeV4l2Device::ReadFrameNumber(frames[0].image), static_cast<int64_t>(frames[0].sequence));
  EXPECT_EQ(cv::norm(frames[0].image, FakeV4l2Device::Pattern({336, 248}, frames[0].sequence), cv::NORM_INF), 0.0);
}

TEST_F(V4l2SourceTest, FrameRateIsSetThroughSParm) {
  auto device = AddDevice();
  auto source = MakeSource();
  ASSERT_TRUE(source->Open().ok());
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kMJPEG, 30);
  std::string message;
  ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kValid) << message;
  EXPECT_DOUBLE_EQ(device->frame_rate(), 30.0);
  EXPECT_EQ(device->s_parm_calls(), 1);

  // 50 fps is not offered: the nearest, 60, is set and reported.
  config = MakeConfig(320, 240, PixelFormat::kMJPEG, 50);
  ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_NE(message.find("60 fps"), std::string::npos) << message;
  EXPECT_DOUBLE_EQ(config.frame_rate, 60.0);
  EXPECT_DOUBLE_EQ(device->frame_rate(), 60.0);
  EXPECT_EQ(device->s_parm_calls(), 2);
  StatusOr<ControlValue> rate = source->GetControl(ControlId::kFrameRate);
  ASSERT_TRUE(rate.ok());
  EXPECT_DOUBLE_EQ(std::get<double>(*rate), 60.0);

  ASSERT_TRUE(source->Start().ok());
  std::vector<Frame> frames = Collect(source.get(), 6);
  ASSERT_EQ(frames.size(), 6u);
  // Buffer timestamps (microseconds) are the device's frame times: 1/60 s apart.
  const int64_t interval_ns = 1000000000 / 60;
  for (size_t i = 1; i < frames.size(); ++i) {
    int64_t frames_apart = static_cast<int64_t>(frames[i].sequence - frames[i - 1].sequence);
    int64_t gap = frames[i].timestamp_ns - frames[i - 1].timestamp_ns;
    EXPECT_NEAR(static_cast<double>(gap), static_cast<double>(frames_apart * interval_ns), 2000.0);
  }
  // uvcvideo refuses S_PARM while streaming; the same rate is no change.
  EXPECT_EQ(source->SetControl(ControlId::kFrameRate, 30.0).code(), StatusCode::kBusy);
  EXPECT_TRUE(source->SetControl(ControlId::kFrameRate, 60.0).ok());
  EXPECT_DOUBLE_EQ(device->frame_rate(), 60.0);
}

TEST_F(V4l2SourceTest, StreamsFramesInOrderAndRestarts) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kMJPEG, 60);
  StartStream(source.get(), &config);
  EXPECT_TRUE(device->streaming());
  EXPECT_EQ(device->allocated_buffers(), 4);
  EXPECT_EQ(device->live_mappings(), 4);
  std::vector<Frame> frames = Collect(source.get(), 20);
  ASSERT_EQ(frames.size(), 20u);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (i > 0) {
      EXPECT_GT(frames[i].sequence, frames[i - 1].sequence);
      EXPECT_GT(frames[i].timestamp_ns, frames[i - 1].timestamp_ns);
    }
    EXPECT_EQ(FakeV4l2Device::ReadFrameNumber(frames[i].image), static_cast<int64_t>(frames[i].sequence));
    EXPECT_EQ(frames[i].metadata.at("v4l2_sequence"), std::to_string(frames[i].sequence));
  }
  EXPECT_EQ(frames.front().sequence, 0u);
  EXPECT_EQ(source->Stats().delivered, 20u);

  ASSERT_TRUE(source->Stop().ok());
  EXPECT_EQ(source->state(), SourceState::kConfigured);
  EXPECT_FALSE(device->streaming());
  EXPECT_EQ(device->live_mappings(), 0);
  EXPECT_EQ(device->allocated_buffers(), 0);
  // The frames already handed out stay valid after Stop.
  EXPECT_EQ(FakeV4l2Device::ReadFrameNumber(frames.back().image), static_cast<int64_t>(frames.back().sequence));

  ASSERT_TRUE(source->Start().ok());
  std::vector<Frame> again = Collect(source.get(), 3);
  ASSERT_EQ(again.size(), 3u);
  EXPECT_EQ(again.front().sequence, 0u);
  source->Close();
  EXPECT_EQ(source->state(), SourceState::kClosed);
  EXPECT_EQ(device->open_handles(), 0);
  EXPECT_EQ(device->live_mappings(), 0);
}

TEST_F(V4l2SourceTest, ExhaustedPoolDropsFramesInsteadOfGrowing) {
  AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kRGB8, 60, /*buffers=*/2);
  StartStream(source.get(), &config);
  std::vector<Frame> held(2);  // both pool buffers leased
  for (Frame& frame : held) ASSERT_TRUE(source->Next(&frame, milliseconds(2000)).ok());
  std::this_thread::sleep_for(milliseconds(200));
  EXPECT_GT(source->Stats().dropped, 3u);
  Frame frame;
  EXPECT_EQ(source->Next(&frame, milliseconds(50)).code(), StatusCode::kTimeout);
  held.clear();  // back to the pool: frames flow again
  std::vector<Frame> more = Collect(source.get(), 3);
  ASSERT_EQ(more.size(), 3u);
  EXPECT_GT(more.front().sequence, 2u);
}

TEST_F(V4l2SourceTest, ControlsListGetAndSet) {
  auto device = AddDevice();
  auto source = MakeSource();
  ASSERT_TRUE(source->Open().ok());

  std::map<ControlId, ControlInfo> listed;
  for (const ControlInfo& info : source->ListControls()) listed[info.id] = info;
  ASSERT_TRUE(listed.count(ControlId::kExposureUs));
  // V4L2 exposure_absolute counts 100 us units: 3..2047, default 156.
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kExposureUs].min), 300.0);
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kExposureUs].max), 204700.0);
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kExposureUs].default_value), 15600.0);
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kGainDb].max), 255.0);
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kFocus].max), 250.0);
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kWhiteBalanceK].min), 2800.0);
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kWhiteBalanceK].default_value), 4600.0);
  EXPECT_TRUE(std::get<bool>(listed[ControlId::kAutoExposure].default_value));
  EXPECT_TRUE(std::get<bool>(listed[ControlId::kAutoFocus].default_value));
  EXPECT_TRUE(std::get<bool>(listed[ControlId::kAutoWhiteBalance].default_value));
  ASSERT_TRUE(listed.count(ControlId::kFrameRate));
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kFrameRate].min), 15.0);
  EXPECT_DOUBLE_EQ(std::get<double>(listed[ControlId::kFrameRate].max), 60.0);

  StatusOr<ControlValue> exposure = source->GetControl(ControlId::kExposureUs);
  ASSERT_TRUE(exposure.ok());
  EXPECT_DOUBLE_EQ(std::get<double>(*exposure), 15600.0);

  // A manual value while the auto mode is on: the camera refuses (EACCES).
  Status refused = source->SetControl(ControlId::kExposureUs, 10000.0);
  EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.message().find("auto_exposure"), std::string::npos) << refused.message();

  ASSERT_TRUE(source->SetControl(ControlId::kAutoExposure, false).ok());
  EXPECT_EQ(device->control(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  ASSERT_TRUE(source->SetControl(ControlId::kExposureUs, 10000.0).ok());
  EXPECT_EQ(device->control(V4L2_CID_EXPOSURE_ABSOLUTE), 100);
  exposure = source->GetControl(ControlId::kExposureUs);
  ASSERT_TRUE(exposure.ok());
  EXPECT_DOUBLE_EQ(std::get<double>(*exposure), 10000.0);
  Status out_of_range = source->SetControl(ControlId::kExposureUs, 1e7);
  EXPECT_EQ(out_of_range.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(out_of_range.message().find("204700"), std::string::npos) << out_of_range.message();
  EXPECT_EQ(source->SetControl(ControlId::kExposureUs, std::string("fast")).code(), StatusCode::kInvalidArgument);

  ASSERT_TRUE(source->SetControl(ControlId::kGainDb, int64_t{100}).ok());
  EXPECT_EQ(device->control(V4L2_CID_GAIN), 100);

  ASSERT_TRUE(source->SetControl(ControlId::kAutoFocus, false).ok());
  ASSERT_TRUE(source->SetControl(ControlId::kFocus, 12.0).ok());
  EXPECT_EQ(device->control(V4L2_CID_FOCUS_ABSOLUTE), 10);  // focus steps by 5
  ASSERT_TRUE(source->SetControl(ControlId::kAutoWhiteBalance, false).ok());
  ASSERT_TRUE(source->SetControl(ControlId::kWhiteBalanceK, 5000.0).ok());
  EXPECT_EQ(device->control(V4L2_CID_WHITE_BALANCE_TEMPERATURE), 5000);

  // Auto exposure on means aperture priority, the mode UVC webcams offer.
  ASSERT_TRUE(source->SetControl(ControlId::kAutoExposure, true).ok());
  EXPECT_EQ(device->control(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_APERTURE_PRIORITY);
  exposure = source->GetControl(ControlId::kAutoExposure);
  ASSERT_TRUE(exposure.ok());
  EXPECT_TRUE(std::get<bool>(*exposure));

  EXPECT_EQ(source->SetControl(ControlId::kWidth, int64_t{100}).code(), StatusCode::kUnsupported);
  StreamConfig config = MakeConfig(640, 480, PixelFormat::kYUYV, 0);
  std::string message;
  ASSERT_NE(source->Configure(&config, &message), ConfigStatus::kInvalid);
  StatusOr<ControlValue> width = source->GetControl(ControlId::kWidth);
  ASSERT_TRUE(width.ok());
  EXPECT_EQ(std::get<int64_t>(*width), 640);
  StatusOr<ControlValue> format = source->GetControl(ControlId::kPixelFormat);
  ASSERT_TRUE(format.ok());
  EXPECT_EQ(std::get<std::string>(*format), "YUYV");
}

TEST_F(V4l2SourceTest, LockControlsTurnsAutoOffAndFreezesValues) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kMJPEG, 60);
  StartStream(source.get(), &config);
  // With auto modes on, the fake's loops move exposure, focus and white balance.
  Collect(source.get(), 3);
  double before = std::get<double>(*source->GetControl(ControlId::kExposureUs));
  Collect(source.get(), 3);
  double after = std::get<double>(*source->GetControl(ControlId::kExposureUs));
  EXPECT_NE(before, after) << "the fake's auto exposure should drift";

  ASSERT_TRUE(source->LockControls({ControlId::kExposureUs, ControlId::kFocus, ControlId::kWhiteBalanceK}).ok());
  EXPECT_EQ(device->control(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  EXPECT_EQ(device->control(V4L2_CID_FOCUS_AUTO), 0);
  EXPECT_EQ(device->control(V4L2_CID_AUTO_WHITE_BALANCE), 0);
  const auto& locked = source->locked_controls();
  ASSERT_TRUE(locked.count(ControlId::kExposureUs));
  ASSERT_TRUE(locked.count(ControlId::kAutoExposure));
  EXPECT_FALSE(std::get<bool>(locked.at(ControlId::kAutoExposure)));
  double locked_exposure = std::get<double>(locked.at(ControlId::kExposureUs));
  double locked_focus = std::get<double>(locked.at(ControlId::kFocus));
  double locked_wb = std::get<double>(locked.at(ControlId::kWhiteBalanceK));
  EXPECT_EQ(device->control(V4L2_CID_EXPOSURE_ABSOLUTE) * 100.0, locked_exposure);

  EXPECT_EQ(source->SetControl(ControlId::kExposureUs, 5000.0).code(), StatusCode::kBusy);
  EXPECT_EQ(source->SetControl(ControlId::kAutoExposure, true).code(), StatusCode::kBusy);
  EXPECT_EQ(source->SetControl(ControlId::kAutoFocus, true).code(), StatusCode::kBusy);

  Collect(source.get(), 5);
  EXPECT_EQ(std::get<double>(*source->GetControl(ControlId::kExposureUs)), locked_exposure);
  EXPECT_EQ(std::get<double>(*source->GetControl(ControlId::kFocus)), locked_focus);
  EXPECT_EQ(std::get<double>(*source->GetControl(ControlId::kWhiteBalanceK)), locked_wb);
}

TEST_F(V4l2SourceTest, UnplugMidStreamReportsDeviceLost) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kYUYV, 60);
  StartStream(source.get(), &config);
  ASSERT_EQ(Collect(source.get(), 3).size(), 3u);
  device->Unplug();

  Status status;
  for (int i = 0; i < 20 && status.ok(); ++i) {
    Frame frame;
    status = source->Next(&frame, milliseconds(1000));
  }
  EXPECT_EQ(status.code(), StatusCode::kDeviceLost);
  EXPECT_NE(status.message().find(kDevicePath), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("reconnect the camera and resume the session"), std::string::npos)
      << status.message();
  EXPECT_EQ(source->state(), SourceState::kError);
  Frame frame;
  EXPECT_EQ(source->Next(&frame, milliseconds(10)).code(), StatusCode::kDeviceLost);
  EXPECT_EQ(source->GetControl(ControlId::kExposureUs).status().code(), StatusCode::kDeviceLost);

  (void)source->Stop();  // STREAMOFF fails with ENODEV; the buffers are unmapped anyway
  EXPECT_EQ(source->state(), SourceState::kError);
  EXPECT_EQ(device->live_mappings(), 0);
  source->Close();
  EXPECT_EQ(source->state(), SourceState::kClosed);
  EXPECT_EQ(device->open_handles(), 0);
  // The node is gone now.
  Status reopen = source->Open();
  EXPECT_EQ(reopen.code(), StatusCode::kNotFound);
}

TEST_F(V4l2SourceTest, CloseWithoutStopAfterUnplugCleansUp) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kMJPEG, 60);
  StartStream(source.get(), &config);
  device->Unplug();
  Frame frame;
  Status status;
  for (int i = 0; i < 20 && status.ok(); ++i) status = source->Next(&frame, milliseconds(1000));
  ASSERT_EQ(source->state(), SourceState::kError);
  source->Close();  // kError: the base class does not call DoStop
  EXPECT_EQ(device->live_mappings(), 0);
  EXPECT_EQ(device->open_handles(), 0);
}

TEST_F(V4l2SourceTest, BusyDeviceIsReportedAsBusy) {
  auto device = AddDevice();
  device->SetBusyOnOpen(true);
  auto source = MakeSource();
  Status open = source->Open();
  EXPECT_EQ(open.code(), StatusCode::kBusy);
  EXPECT_NE(open.message().find(kDevicePath), std::string::npos) << open.message();
  EXPECT_NE(open.message().find("another program"), std::string::npos) << open.message();
  EXPECT_EQ(source->state(), SourceState::kClosed);
  device->SetBusyOnOpen(false);

  // A second client while the first streams: S_FMT is refused with EBUSY.
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kMJPEG, 60);
  StartStream(source.get(), &config);
  auto second = MakeSource();
  ASSERT_TRUE(second->Open().ok());
  StreamConfig other = MakeConfig(640, 480, PixelFormat::kYUYV, 30);
  std::string message;
  EXPECT_EQ(second->Configure(&other, &message), ConfigStatus::kInvalid);
  EXPECT_NE(message.find("in use by another program"), std::string::npos) << message;
  EXPECT_EQ(second->state(), SourceState::kOpen);
  EXPECT_EQ(Collect(source.get(), 2).size(), 2u);  // the first is unharmed
}

TEST_F(V4l2SourceTest, MissingAndNonCaptureNodes) {
  auto missing = MakeSource("/dev/video3");
  Status status = missing->Open();
  EXPECT_EQ(status.code(), StatusCode::kNotFound);
  EXPECT_EQ(status.message(),
            "no video device /dev/video3: plug the camera in, check `ls /dev/video*`, or list cameras with "
            "`viewsphere cameras`");

  FakeV4l2Device::Options metadata;
  metadata.video_capture = false;
  AddDevice(metadata, "/dev/video1");
  auto source = MakeSource("/dev/video1");
  status = source->Open();
  EXPECT_EQ(status.code(), StatusCode::kUnsupported);
  EXPECT_NE(status.message().find("not a video capture device"), std::string::npos) << status.message();
  EXPECT_EQ(source->state(), SourceState::kClosed);
}

TEST_F(V4l2SourceTest, CorruptFramesAreSkippedAndCounted) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kMJPEG, 60);
  StartStream(source.get(), &config);
  ASSERT_EQ(Collect(source.get(), 2).size(), 2u);
  device->CorruptNextFrames(2, FakeCorruption::kGarbage);
  // More frames than the driver and queue can hold, so the damaged ones have
  // been dequeued before the last of these.
  std::vector<Frame> frames = Collect(source.get(), 12);
  ASSERT_EQ(frames.size(), 12u);
  EXPECT_EQ(source->Stats().errors, 2u);
  device->CorruptNextFrames(1, FakeCorruption::kTruncated);
  std::vector<Frame> later = Collect(source.get(), 12);
  ASSERT_EQ(later.size(), 12u);
  EXPECT_EQ(source->Stats().errors, 3u);
  ExpectMjpegFrames(later, {320, 240});
  EXPECT_EQ(source->state(), SourceState::kStreaming);
}

TEST_F(V4l2SourceTest, ShortRawFramesAreSkippedAndCounted) {
  auto device = AddDevice();
  auto source = MakeSource();
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kYUYV, 60);
  StartStream(source.get(), &config);
  device->CorruptNextFrames(1, FakeCorruption::kTruncated);
  ASSERT_EQ(Collect(source.get(), 10).size(), 10u);
  EXPECT_EQ(source->Stats().errors, 1u);
}

// A device offering one uncompressed format at 320x240, 60 fps.
FakeV4l2Device::Options OneRawFormat(uint32_t fourcc) {
  FakeV4l2Format format;
  format.fourcc = fourcc;
  format.sizes = {{320, 240}};
  format.frame_rates = {60.0};
  FakeV4l2Device::Options options;
  options.formats = {format};
  return options;
}

// What the source must deliver for fake frame `frame_number` of `fourcc`:
// the pattern itself for RGB24/BGR24 (lossless), its grey for GREY, and the
// one OpenCV conversion of the fake's packed YUYV rows for YUYV.
cv::Mat ExpectedFrame(uint32_t fourcc, cv::Size size, uint64_t frame_number) {
  cv::Mat expected;
  switch (fourcc) {
    case V4L2_PIX_FMT_YUYV:
      cv::cvtColor(FakeV4l2Device::WirePixels(fourcc, size, frame_number), expected, cv::COLOR_YUV2BGR_YUYV);
      break;
    case V4L2_PIX_FMT_GREY: cv::cvtColor(FakeV4l2Device::Pattern(size, frame_number), expected, cv::COLOR_BGR2GRAY); break;
    default: expected = FakeV4l2Device::Pattern(size, frame_number); break;
  }
  return expected;
}

// Drivers may pad each row (bytesperline > width x bytes per pixel); the rows
// must be read at that stride. The fake fills the padding with 0xA5, so a
// reader assuming packed rows would shift every row after the first: the
// frames must match exactly (no tolerance), including paddings that are not
// a multiple of the pixel size.
TEST_F(V4l2SourceTest, PaddedRowsAreReadAtTheDriversStrideExactly) {
  struct Case {
    uint32_t fourcc;
    PixelFormat format;
    int bytes_per_pixel;
    uint32_t padding;
  };
  for (const Case& c : {Case{V4L2_PIX_FMT_RGB24, PixelFormat::kRGB8, 3, 64},
                        Case{V4L2_PIX_FMT_RGB24, PixelFormat::kRGB8, 3, 4},
                        Case{V4L2_PIX_FMT_BGR24, PixelFormat::kBGR8, 3, 7},
                        Case{V4L2_PIX_FMT_GREY, PixelFormat::kGray8, 1, 13},
                        Case{V4L2_PIX_FMT_YUYV, PixelFormat::kYUYV, 2, 6}}) {
    SCOPED_TRACE(std::string(PixelFormatName(c.format)) + " padding " + std::to_string(c.padding));
    syscalls_ = std::make_shared<FakeV4l2Syscalls>();
    FakeV4l2Device::Options options = OneRawFormat(c.fourcc);
    options.row_padding = c.padding;
    AddDevice(options);
    auto source = MakeSource();
    StreamConfig config = MakeConfig(320, 240, c.format, 60);
    StartStream(source.get(), &config);
    std::vector<Frame> frames = Collect(source.get(), 3);
    ASSERT_EQ(frames.size(), 3u);
    const uint32_t bytesperline = 320 * c.bytes_per_pixel + c.padding;
    for (const Frame& frame : frames) {
      EXPECT_EQ(frame.source_format, c.format);
      EXPECT_EQ(frame.metadata.at("v4l2_bytesused"), std::to_string(bytesperline * 240));
      const uint64_t number = std::stoull(frame.metadata.at("v4l2_sequence"));
      const cv::Mat expected = ExpectedFrame(c.fourcc, {320, 240}, number);
      ASSERT_EQ(frame.image.size(), expected.size());
      ASSERT_EQ(frame.image.type(), expected.type());
      EXPECT_EQ(cv::norm(frame.image, expected, cv::NORM_INF), 0.0) << "frame " << number;
    }
    source->Close();
  }
}

// A bytesperline below width x bytes per pixel cannot hold a row: such a
// driver is refused at Configure(), naming the device and the numbers,
// instead of reading rows that overlap.
TEST_F(V4l2SourceTest, BytesPerLineSmallerThanARowIsRefused) {
  struct Case {
    uint32_t fourcc;
    PixelFormat format;
    uint32_t reported;
    std::string needed;
  };
  for (const Case& c : {Case{V4L2_PIX_FMT_RGB24, PixelFormat::kRGB8, 954, "960 bytes (320 pixels x 3 bytes)"},
                        Case{V4L2_PIX_FMT_YUYV, PixelFormat::kYUYV, 320, "640 bytes (320 pixels x 2 bytes)"},
                        Case{V4L2_PIX_FMT_GREY, PixelFormat::kGray8, 319, "320 bytes (320 pixels x 1 byte)"}}) {
    SCOPED_TRACE(PixelFormatName(c.format));
    syscalls_ = std::make_shared<FakeV4l2Syscalls>();
    FakeV4l2Device::Options options = OneRawFormat(c.fourcc);
    options.reported_bytesperline = c.reported;
    auto device = AddDevice(options);
    auto source = MakeSource();
    ASSERT_TRUE(source->Open().ok());
    StreamConfig config = MakeConfig(320, 240, c.format, 60);
    std::string message;
    EXPECT_EQ(source->Configure(&config, &message), ConfigStatus::kInvalid) << message;
    EXPECT_NE(message.find("/dev/video0 (Fake V4L2 Camera)"), std::string::npos) << message;
    EXPECT_NE(message.find("bytesperline " + std::to_string(c.reported)), std::string::npos) << message;
    EXPECT_NE(message.find(c.needed), std::string::npos) << message;
    EXPECT_NE(message.find(std::string("320x240 ") + PixelFormatName(c.format)), std::string::npos) << message;
    EXPECT_EQ(source->Start().code(), StatusCode::kFailedPrecondition);
    EXPECT_FALSE(device->streaming());
    source->Close();
  }
}

// sizeimage must hold bytesperline x height bytes.
TEST_F(V4l2SourceTest, SizeImageSmallerThanItsRowsIsRefused) {
  FakeV4l2Device::Options options = OneRawFormat(V4L2_PIX_FMT_RGB24);
  options.row_padding = 4;                  // bytesperline 964
  options.reported_sizeimage = 964 * 240 - 1;  // 231359
  auto device = AddDevice(options);
  auto source = MakeSource();
  ASSERT_TRUE(source->Open().ok());
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kRGB8, 60);
  std::string message;
  EXPECT_EQ(source->Configure(&config, &message), ConfigStatus::kInvalid) << message;
  EXPECT_NE(message.find("/dev/video0 (Fake V4L2 Camera)"), std::string::npos) << message;
  EXPECT_NE(message.find("sizeimage 231359"), std::string::npos) << message;
  EXPECT_NE(message.find("231360 bytes (bytesperline 964 x 240 rows)"), std::string::npos) << message;
  EXPECT_FALSE(device->streaming());

  // The same padded stride with a sizeimage that holds it streams.
  syscalls_ = std::make_shared<FakeV4l2Syscalls>();
  options.reported_sizeimage = 0;
  AddDevice(options);
  source = MakeSource();
  StartStream(source.get(), &config);
  std::vector<Frame> frames = Collect(source.get(), 1);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(cv::norm(frames[0].image,
                     ExpectedFrame(V4L2_PIX_FMT_RGB24, {320, 240}, std::stoull(frames[0].metadata.at("v4l2_sequence"))),
                     cv::NORM_INF),
            0.0);
}

TEST_F(V4l2SourceTest, EnumeratesCaptureNodesOfADeviceDirectory) {
  std::string pattern = ::testing::TempDir() + "/v4l2_enum_XXXXXX";
  ASSERT_NE(mkdtemp(pattern.data()), nullptr);
  const std::string dir = pattern;
  struct RemoveDir {
    std::string path;
    ~RemoveDir() { std::filesystem::remove_all(path); }
  } remove_dir{dir};
  for (const char* name : {"video0", "video1", "video10", "videoX", "media0"}) std::ofstream(dir + "/" + name) << "";
  FakeV4l2Device::Options camera;
  camera.card = "Desk Camera";
  AddDevice(camera, dir + "/video0");
  FakeV4l2Device::Options metadata;
  metadata.video_capture = false;
  AddDevice(metadata, dir + "/video1");
  AddDevice({}, dir + "/video10")->SetBusyOnOpen(true);

  Backend backend = MakeV4l2Backend(syscalls_, dir);
  StatusOr<std::vector<DeviceInfo>> devices = backend.enumerate();
  ASSERT_TRUE(devices.ok()) << devices.status().ToString();
  ASSERT_EQ(devices->size(), 2u);
  EXPECT_EQ((*devices)[0].uri, "v4l2:" + dir + "/video0");
  EXPECT_EQ((*devices)[0].name, "Desk Camera");
  EXPECT_NE((*devices)[0].details.find("MJPEG up to 1280x720"), std::string::npos) << (*devices)[0].details;
  EXPECT_EQ((*devices)[1].uri, "v4l2:" + dir + "/video10");
  EXPECT_NE((*devices)[1].details.find("EBUSY"), std::string::npos) << (*devices)[1].details;

  // "v4l2:0" is shorthand for the directory's video0.
  StatusOr<std::unique_ptr<FrameSource>> source = backend.create("0");
  ASSERT_TRUE(source.ok());
  EXPECT_TRUE((*source)->Open().ok());
  EXPECT_EQ((*source)->Info().model, "Desk Camera");
  EXPECT_EQ((*source)->Info().uri, "v4l2:" + dir + "/video0");
  (*source)->Close();
}

TEST(V4l2RealDeviceTest, MissingNodeThroughLibv4l2IsNotFound) {
  Backend backend = MakeV4l2Backend();
  EXPECT_EQ(backend.scheme, "v4l2");
  EXPECT_TRUE(backend.built);
  EXPECT_EQ(backend.capabilities, kCapLive | kCapControls | kCapEnumerate);
  StatusOr<std::unique_ptr<FrameSource>> source = backend.create("/dev/video99");
  ASSERT_TRUE(source.ok());
  Status status = (*source)->Open();
  EXPECT_EQ(status.code(), StatusCode::kNotFound);
  EXPECT_NE(status.message().find("/dev/video99"), std::string::npos) << status.message();
  EXPECT_EQ((*source)->state(), SourceState::kClosed);
  EXPECT_EQ(backend.create("").status().code(), StatusCode::kInvalidArgument);
}

TEST(V4l2RealDeviceTest, NonV4l2NodeThroughLibv4l2IsUnsupported) {
  StatusOr<std::unique_ptr<FrameSource>> source = MakeV4l2Backend().create("/dev/null");
  ASSERT_TRUE(source.ok());
  Status status = (*source)->Open();
  EXPECT_EQ(status.code(), StatusCode::kUnsupported) << status.ToString();
  EXPECT_NE(status.message().find("/dev/null is not a V4L2 video device"), std::string::npos) << status.message();
}

TEST(V4l2RealDeviceTest, EnumeratesThisMachinesDevices) {
  bool any_node = false;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator("/dev", error)) {
    std::string name = entry.path().filename().string();
    any_node |= name.rfind("video", 0) == 0 && name.size() > 5 &&
                std::all_of(name.begin() + 5, name.end(), [](char c) { return c >= '0' && c <= '9'; });
  }
  StatusOr<std::vector<DeviceInfo>> devices = MakeV4l2Backend().enumerate();
  ASSERT_TRUE(devices.ok()) << devices.status().ToString();
  if (!any_node) {
    EXPECT_TRUE(devices->empty());
  }
  for (const DeviceInfo& device : *devices) EXPECT_EQ(device.uri.rfind("v4l2:/dev/video", 0), 0u) << device.uri;
}

}  // namespace
}  // namespace viewsphere
