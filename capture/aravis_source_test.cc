#include "capture/aravis_source.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <mutex>
#include <random>
#include <thread>

#include <arv.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "capture/aravis_fake_gv.h"
#include "capture/source_registry.h"

namespace viewsphere {
namespace {

using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

// Wire bytes the fake camera copies into every buffer instead of its own pattern.
struct InjectedPixels {
  std::mutex mutex;
  cv::Mat wire;  // rows x (cols * bytes per pixel) as the camera sends them
};

// Runs on the fake's stream thread. The fake reports a received size of 0 to
// custom patterns, so the buffer's geometry decides whether the bytes fit.
void FillWithInjected(ArvBuffer* buffer, void* data, guint32, guint32, ArvPixelFormat) {
  auto* injected = static_cast<InjectedPixels*>(data);
  std::lock_guard<std::mutex> lock(injected->mutex);
  void* bytes = const_cast<void*>(arv_buffer_get_data(buffer, nullptr));
  size_t image_bytes = static_cast<size_t>(arv_buffer_get_image_width(buffer)) *
                       arv_buffer_get_image_height(buffer) *
                       ARV_PIXEL_FORMAT_BIT_PER_PIXEL(arv_buffer_get_image_pixel_format(buffer)) / 8;
  size_t wire_bytes = injected->wire.total() * injected->wire.elemSize();
  if (bytes && injected->wire.isContinuous() && image_bytes == wire_bytes)
    std::memcpy(bytes, injected->wire.data, wire_bytes);
}

void InjectPixels(AravisSource& source, InjectedPixels* injected) {
  ArvCamera* camera = source.camera_for_testing();
  ASSERT_NE(camera, nullptr);
  ArvFakeCamera* fake = arv_fake_device_get_fake_camera(ARV_FAKE_DEVICE(arv_camera_get_device(camera)));
  ASSERT_NE(fake, nullptr);
  arv_fake_camera_set_fill_pattern(fake, FillWithInjected, injected);
}

std::unique_ptr<AravisSource> OpenSource(const std::string& location) {
  StatusOr<AravisOptions> options = AravisOptions::FromLocation(location);
  EXPECT_TRUE(options.ok()) << options.status().ToString();
  if (!options.ok()) return nullptr;
  auto source = std::make_unique<AravisSource>(*options);
  Status status = source->Open();
  EXPECT_TRUE(status.ok()) << status.ToString();
  if (!status.ok()) return nullptr;
  return source;
}

StreamConfig MakeConfig(int width, int height, PixelFormat format, double fps) {
  StreamConfig config;
  config.width = width;
  config.height = height;
  config.pixel_format = format;
  config.frame_rate = fps;
  config.buffer_count = 4;
  return config;
}

// Next() until a frame arrives or `deadline_ms` passes.
Status NextFrame(FrameSource& source, Frame* frame, int deadline_ms = 3000) {
  auto deadline = Clock::now() + milliseconds(deadline_ms);
  Status status;
  do {
    status = source.Next(frame, milliseconds(200));
  } while (status.code() == StatusCode::kTimeout && Clock::now() < deadline);
  return status;
}

TEST(AravisOptionsTest, ParsesDeviceIdAndQuery) {
  StatusOr<AravisOptions> options = AravisOptions::FromLocation("127.0.0.1?packet_size=8000&probe_ms=500");
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  EXPECT_EQ(options->device_id, "127.0.0.1");
  EXPECT_EQ(options->packet_size, 8000);
  EXPECT_EQ(options->probe_ms, 500);
  EXPECT_EQ(options->ToUri(), "aravis:127.0.0.1?packet_size=8000&probe_ms=500");

  StatusOr<AravisOptions> unknown = AravisOptions::FromLocation("Fake_1?exposure=3");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("exposure"), std::string::npos);
  EXPECT_FALSE(AravisOptions::FromLocation("Fake_1?packet_size=big").ok());
  EXPECT_FALSE(AravisOptions::FromLocation("Fake_1?packet_size=70000").ok());
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(AravisOptionsTest, InterfaceAndAddressPinWhereTheCameraIsLookedFor) {
  StatusOr<AravisOptions> fake = AravisOptions::FromLocation("Fake_1?interface=Fake");
  ASSERT_TRUE(fake.ok()) << fake.status().ToString();
  EXPECT_EQ(fake->device_id, "Fake_1");
  EXPECT_EQ(fake->interface_name, "Fake");
  EXPECT_EQ(fake->address, "");
  EXPECT_EQ(fake->ToUri(), "aravis:Fake_1?interface=Fake");

  StatusOr<AravisOptions> address = AravisOptions::FromLocation("?address=127.0.0.1&packet_size=8000");
  ASSERT_TRUE(address.ok()) << address.status().ToString();
  EXPECT_EQ(address->device_id, "");
  EXPECT_EQ(address->address, "127.0.0.1");
  EXPECT_EQ(address->packet_size, 8000);
  EXPECT_EQ(address->ToUri(), "aravis:?packet_size=8000&address=127.0.0.1");

  StatusOr<AravisOptions> subnet =
      AravisOptions::FromLocation("Basler-21345678?interface=GigEVision&address=192.168.1.0/24");
  ASSERT_TRUE(subnet.ok()) << subnet.status().ToString();
  EXPECT_EQ(subnet->interface_name, "GigEVision");
  EXPECT_EQ(subnet->address, "192.168.1.0/24");
  EXPECT_EQ(subnet->ToUri(), "aravis:Basler-21345678?interface=GigEVision&address=192.168.1.0/24");

  // A bad interface name is refused, naming the URI and listing the valid ones.
  for (const char* bad : {"Fake_1?interface=Firewire", "Fake_1?interface=fake", "Fake_1?interface="}) {
    StatusOr<AravisOptions> refused = AravisOptions::FromLocation(bad);
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
    EXPECT_TRUE(Contains(refused.status().message(), std::string("'aravis:") + bad + "'")) << refused.status().message();
    EXPECT_TRUE(Contains(refused.status().message(), "Fake, GigEVision, USB3Vision")) << refused.status().message();
  }
  // The valid names are exactly Aravis' interface ids.
  std::vector<std::string> aravis_ids;
  for (unsigned i = 0; i < arv_get_n_interfaces(); ++i) aravis_ids.push_back(arv_get_interface_id(i));
  std::sort(aravis_ids.begin(), aravis_ids.end());
  EXPECT_EQ(AravisInterfaceNames(), aravis_ids);

  // address= takes an IPv4 address or subnet, and only for GigE Vision.
  for (const char* bad : {"?address=localhost", "?address=127.0.0.256", "?address=10.0.0.0/33", "?address=",
                          "?address=1.2.3", "?address=10.0.0.0/", "?address=::1"}) {
    StatusOr<AravisOptions> refused = AravisOptions::FromLocation(bad);
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
    EXPECT_TRUE(Contains(refused.status().message(), std::string("'aravis:") + bad + "'")) << refused.status().message();
    EXPECT_TRUE(Contains(refused.status().message(), "address=192.168.1.0/24")) << refused.status().message();
  }
  StatusOr<AravisOptions> conflict = AravisOptions::FromLocation("Fake_1?interface=Fake&address=127.0.0.1");
  ASSERT_FALSE(conflict.ok());
  EXPECT_EQ(conflict.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(conflict.status().message(), "GigEVision")) << conflict.status().message();
}

TEST(AravisBackendTest, RegistersCapabilitiesAndCreatesFromUri) {
  Backend backend = MakeAravisBackend();
  EXPECT_EQ(backend.scheme, "aravis");
  EXPECT_TRUE(backend.built);
  EXPECT_EQ(backend.capabilities, kCapLive | kCapControls | kCapEnumerate);
  SourceRegistry registry;
  registry.Register(backend);
  StatusOr<std::unique_ptr<FrameSource>> source = registry.Create("aravis:Fake_1");
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  ASSERT_TRUE((*source)->Open().ok());
  EXPECT_EQ((*source)->Info().backend, "aravis");
  EXPECT_EQ((*source)->Info().model, "Aravis Fake");
  EXPECT_EQ((*source)->Info().serial, "1");
  EXPECT_EQ((*source)->Info().pixel_pitch_um, 0.0);  // the fake has no SensorPixelWidth

  // Once the Fake interface is on, enumerate lists the in-process fake.
  StatusOr<std::vector<DeviceInfo>> devices = backend.enumerate();
  ASSERT_TRUE(devices.ok());
  bool listed = false;
  for (const DeviceInfo& d : *devices) {
    if (d.uri != "aravis:Fake_1") continue;
    listed = true;
    EXPECT_EQ(d.interface_name, "Fake");  // arv_get_device_protocol
    EXPECT_TRUE(Contains(d.details, "physical id Fake_1")) << d.details;
  }
  EXPECT_TRUE(listed);
  EXPECT_EQ(registry.Create("aravis:Fake_1?nope=1").status().code(), StatusCode::kInvalidArgument);
}

TEST(AravisSourceTest, FakeDeliversConfiguredSizeAndFormatWithOneCopy) {
  struct Case {
    PixelFormat format;
    int cv_type;
  };
  for (Case c : {Case{PixelFormat::kGray8, CV_8UC1}, Case{PixelFormat::kRGB8, CV_8UC3},
                 Case{PixelFormat::kBayerGB8, CV_8UC3}, Case{PixelFormat::kGray16, CV_16UC1}}) {
    SCOPED_TRACE(PixelFormatName(c.format));
    auto source = OpenSource("Fake_1");
    ASSERT_NE(source, nullptr);
    StreamConfig config = MakeConfig(640, 480, c.format, 100.0);
    std::string message;
    ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kValid) << message;
    ASSERT_TRUE(source->Start().ok());
    uint64_t last_sequence = 0;
    for (int i = 0; i < 3; ++i) {
      Frame frame;
      Status status = NextFrame(*source, &frame);
      ASSERT_TRUE(status.ok()) << status.ToString();
      EXPECT_EQ(frame.image.cols, 640);
      EXPECT_EQ(frame.image.rows, 480);
      EXPECT_EQ(frame.image.type(), c.cv_type);
      EXPECT_EQ(frame.source_format, c.format);
      EXPECT_EQ(frame.copies, 1);
      EXPECT_GT(frame.lease.use_count(), 0);  // holds a pooled buffer
      EXPECT_GT(frame.timestamp_ns, 0);
      if (i > 0) {
        EXPECT_GT(frame.sequence, last_sequence);
      }
      last_sequence = frame.sequence;
    }
    EXPECT_EQ(source->Stats().delivered, 3u);
    EXPECT_TRUE(source->Stop().ok());
    source->Close();
    EXPECT_EQ(source->state(), SourceState::kClosed);
  }
}

TEST(AravisSourceTest, FakeFrameRateIsRoughlyAsConfigured) {
  auto source = OpenSource("Fake_1");
  ASSERT_NE(source, nullptr);
  StreamConfig config = MakeConfig(640, 480, PixelFormat::kGray8, 30.0);
  ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(NextFrame(*source, &frame).ok());
  auto start = Clock::now();
  int frames = 0;
  while (Clock::now() - start < milliseconds(1000)) {
    Status status = source->Next(&frame, milliseconds(500));
    ASSERT_TRUE(status.ok()) << status.ToString();
    ++frames;
  }
  double fps = frames / std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_GE(fps, 20.0);
  EXPECT_LE(fps, 40.0);
  // Frame rate changes are allowed while streaming.
  EXPECT_TRUE(source->SetControl(ControlId::kFrameRate, 50.0).ok());
  StatusOr<ControlValue> rate = source->GetControl(ControlId::kFrameRate);
  ASSERT_TRUE(rate.ok());
  EXPECT_NEAR(std::get<double>(*rate), 50.0, 0.1);
}

TEST(AravisSourceTest, InjectedMono8AndRgb8PixelsArriveExactly) {
  const int width = 320, height = 240;
  // Mono8: a pattern with every byte value and no symmetry.
  {
    InjectedPixels injected;
    injected.wire.create(height, width, CV_8UC1);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) injected.wire.at<uint8_t>(y, x) = static_cast<uint8_t>(x * 3 + y * 7);
    auto source = OpenSource("Fake_1");
    ASSERT_NE(source, nullptr);
    InjectPixels(*source, &injected);
    StreamConfig config = MakeConfig(width, height, PixelFormat::kGray8, 100.0);
    ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
    ASSERT_TRUE(source->Start().ok());
    Frame frame;
    Status next = NextFrame(*source, &frame);
    ASSERT_TRUE(next.ok()) << next.ToString() << " errors " << source->Stats().errors;
    ASSERT_EQ(frame.image.type(), CV_8UC1);
    EXPECT_EQ(cv::countNonZero(frame.image != injected.wire), 0);
    source->Close();
  }
  // RGB8 on the wire -> BGR to the app, built here by hand (not by cvtColor).
  {
    InjectedPixels injected;
    injected.wire.create(height, width, CV_8UC3);
    cv::Mat expected_bgr(height, width, CV_8UC3);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        uint8_t r = static_cast<uint8_t>(x), g = static_cast<uint8_t>(y), b = static_cast<uint8_t>(x ^ (y * 5));
        injected.wire.at<cv::Vec3b>(y, x) = cv::Vec3b(r, g, b);  // wire order R, G, B
        expected_bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(b, g, r);
      }
    auto source = OpenSource("Fake_1");
    ASSERT_NE(source, nullptr);
    InjectPixels(*source, &injected);
    StreamConfig config = MakeConfig(width, height, PixelFormat::kRGB8, 100.0);
    ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
    ASSERT_TRUE(source->Start().ok());
    Frame frame;
    ASSERT_TRUE(NextFrame(*source, &frame).ok());
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    cv::Mat diff;
    cv::absdiff(frame.image, expected_bgr, diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
    EXPECT_EQ(frame.copies, 1);
    source->Close();
  }
}

// Offset of the R, G (twice) and B sites in the 2x2 cell of each GenICam order.
struct BayerCase {
  PixelFormat format;
  int opencv_code;
  cv::Point r, b;  // G fills the other two sites
};

TEST(AravisSourceTest, InjectedBayerMosaicsAreDemosaicedInTheirOrder) {
  const int width = 64, height = 48;
  const BayerCase cases[] = {
      {PixelFormat::kBayerRG8, cv::COLOR_BayerRGGB2BGR, {0, 0}, {1, 1}},
      {PixelFormat::kBayerGR8, cv::COLOR_BayerGRBG2BGR, {1, 0}, {0, 1}},
      {PixelFormat::kBayerGB8, cv::COLOR_BayerGBRG2BGR, {0, 1}, {1, 0}},
      {PixelFormat::kBayerBG8, cv::COLOR_BayerBGGR2BGR, {1, 1}, {0, 0}},
  };
  std::mt19937 rng(7);
  for (const BayerCase& c : cases) {
    SCOPED_TRACE(PixelFormatName(c.format));
    auto source = OpenSource("Fake_1");
    ASSERT_NE(source, nullptr);
    InjectedPixels injected;
    injected.wire.create(height, width, CV_8UC1);
    // A flat scene of B=30, G=100, R=200 seen through this order's colour filters.
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        cv::Point cell(x % 2, y % 2);
        injected.wire.at<uint8_t>(y, x) = cell == c.r ? 200 : cell == c.b ? 30 : 100;
      }
    InjectPixels(*source, &injected);
    StreamConfig config = MakeConfig(width, height, c.format, 100.0);
    ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
    ASSERT_TRUE(source->Start().ok());
    Frame frame;
    ASSERT_TRUE(NextFrame(*source, &frame).ok());
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    EXPECT_EQ(frame.copies, 1);
    // Away from the border the demosaiced flat scene is exactly its colour.
    cv::Mat interior = frame.image(cv::Rect(2, 2, width - 4, height - 4));
    cv::Mat expected(interior.size(), CV_8UC3, cv::Scalar(30, 100, 200));
    cv::Mat diff;
    cv::absdiff(interior, expected, diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0) << "centre pixel " << frame.image.at<cv::Vec3b>(24, 32);

    // A random mosaic comes out as OpenCV demosaics it.
    {
      std::lock_guard<std::mutex> lock(injected.mutex);
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) injected.wire.at<uint8_t>(y, x) = static_cast<uint8_t>(rng());
    }
    cv::Mat expected_random;
    {
      std::lock_guard<std::mutex> lock(injected.mutex);
      cv::cvtColor(injected.wire, expected_random, c.opencv_code);
    }
    // Frames already in the queue carry the flat mosaic; wait for the new one.
    bool matched = false;
    for (int i = 0; i < 20 && !matched; ++i) {
      ASSERT_TRUE(NextFrame(*source, &frame).ok());
      cv::Mat d;
      cv::absdiff(frame.image, expected_random, d);
      matched = cv::countNonZero(d.reshape(1)) == 0;
    }
    EXPECT_TRUE(matched);
    source->Close();
  }
}

TEST(AravisSourceTest, NoFrameInTimeIsTimeoutNamingTheDevice) {
  auto source = OpenSource("Fake_1");
  ASSERT_NE(source, nullptr);
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kGray8, 1.0);
  ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(NextFrame(*source, &frame, 3000).ok());
  Status status = source->Next(&frame, milliseconds(100));  // the next one is ~1 s away
  EXPECT_EQ(status.code(), StatusCode::kTimeout) << status.ToString();
  EXPECT_NE(status.message().find("Fake_1"), std::string::npos) << status.message();
  EXPECT_EQ(source->state(), SourceState::kStreaming);  // a timeout is not an error
}

TEST(AravisSourceTest, HeldFramesDropNewOnesInsteadOfAllocating) {
  auto source = OpenSource("Fake_1");
  ASSERT_NE(source, nullptr);
  StreamConfig config = MakeConfig(320, 240, PixelFormat::kRGB8, 200.0);
  config.buffer_count = 2;
  ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
  ASSERT_TRUE(source->Start().ok());
  Frame held[2];
  ASSERT_TRUE(NextFrame(*source, &held[0]).ok());
  ASSERT_TRUE(NextFrame(*source, &held[1]).ok());
  EXPECT_NE(held[0].image.data, held[1].image.data);
  // Both pooled buffers are with the app: new frames are dropped, not queued.
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_GT(source->Stats().dropped, 0u);
  Frame frame;
  EXPECT_EQ(source->Next(&frame, milliseconds(100)).code(), StatusCode::kTimeout);
  // Handing one back lets frames flow again, into that same buffer.
  const uchar* returned = held[0].image.data;
  held[0] = Frame();
  ASSERT_TRUE(NextFrame(*source, &frame).ok());
  EXPECT_EQ(frame.image.data, returned);
}

TEST(AravisSourceTest, ImpossibleRequestsAreAdjustedAndReported) {
  auto source = OpenSource("Fake_1?packet_size=8000");
  ASSERT_NE(source, nullptr);
  StreamConfig config = MakeConfig(5000, 480, PixelFormat::kMJPEG, 5000.0);
  std::string message;
  ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_EQ(config.width, 2048);  // the fake's sensor width
  EXPECT_EQ(config.height, 480);
  EXPECT_NE(config.pixel_format, PixelFormat::kMJPEG);
  EXPECT_NEAR(config.frame_rate, 1000.0, 1.0);
  EXPECT_NE(message.find("width 5000"), std::string::npos) << message;
  EXPECT_NE(message.find("MJPEG"), std::string::npos) << message;
  EXPECT_NE(message.find("frame rate"), std::string::npos) << message;
  EXPECT_NE(message.find("not a GigE Vision camera"), std::string::npos) << message;
  EXPECT_NE(message.find("Fake_1"), std::string::npos) << message;

  // A region of interest with an offset fits; one past the sensor edge is moved.
  source = OpenSource("Fake_1");
  ASSERT_NE(source, nullptr);
  StreamConfig roi = MakeConfig(640, 480, PixelFormat::kGray8, 30.0);
  roi.offset_x = 100;
  roi.offset_y = 50;
  ASSERT_EQ(source->Configure(&roi, &message), ConfigStatus::kValid) << message;
  EXPECT_EQ(roi.offset_x, 100);
  roi.offset_x = 1900;
  ASSERT_EQ(source->Configure(&roi, &message), ConfigStatus::kAdjusted);
  EXPECT_EQ(roi.offset_x, 2048 - 640);
  EXPECT_NE(message.find("offset_x"), std::string::npos) << message;
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(NextFrame(*source, &frame).ok());
  EXPECT_EQ(frame.image.size(), cv::Size(640, 480));
}

TEST(AravisSourceTest, ControlsReadWriteAndRefuseGeometryWhileStreaming) {
  auto source = OpenSource("Fake_1");
  ASSERT_NE(source, nullptr);
  ASSERT_TRUE(source->SetControl(ControlId::kExposureUs, 20000.0).ok());
  StatusOr<ControlValue> exposure = source->GetControl(ControlId::kExposureUs);
  ASSERT_TRUE(exposure.ok());
  EXPECT_NEAR(std::get<double>(*exposure), 20000.0, 1.0);
  ASSERT_TRUE(source->SetControl(ControlId::kGainDb, 4.0).ok());
  EXPECT_NEAR(std::get<double>(*source->GetControl(ControlId::kGainDb)), 4.0, 1e-6);
  EXPECT_EQ(source->SetControl(ControlId::kGainDb, 1e6).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(source->SetControl(ControlId::kExposureUs, true).code(), StatusCode::kInvalidArgument);
  // The fake has neither white balance nor focus nor auto exposure.
  EXPECT_EQ(source->GetControl(ControlId::kWhiteBalanceK).status().code(), StatusCode::kUnsupported);
  EXPECT_EQ(source->GetControl(ControlId::kAutoWhiteBalance).status().code(), StatusCode::kUnsupported);
  EXPECT_EQ(source->GetControl(ControlId::kFocus).status().code(), StatusCode::kUnsupported);
  EXPECT_EQ(source->GetControl(ControlId::kAutoExposure).status().code(), StatusCode::kUnsupported);

  StreamConfig config = MakeConfig(320, 240, PixelFormat::kGray8, 50.0);
  ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
  EXPECT_EQ(std::get<std::string>(*source->GetControl(ControlId::kPixelFormat)), "Mono8");
  EXPECT_EQ(std::get<int64_t>(*source->GetControl(ControlId::kWidth)), 320);
  std::vector<ControlInfo> controls = source->ListControls();
  EXPECT_GE(controls.size(), 5u);
  ASSERT_TRUE(source->Start().ok());
  EXPECT_EQ(source->SetControl(ControlId::kWidth, int64_t{256}).code(), StatusCode::kBusy);
  EXPECT_EQ(source->SetControl(ControlId::kHeight, int64_t{128}).code(), StatusCode::kBusy);
  EXPECT_EQ(source->SetControl(ControlId::kPixelFormat, std::string("RGB8")).code(), StatusCode::kBusy);
  EXPECT_TRUE(source->SetControl(ControlId::kExposureUs, 15000.0).ok());
  ASSERT_TRUE(source->Stop().ok());
  // Stopped, geometry may change again and the next stream has it.
  ASSERT_TRUE(source->SetControl(ControlId::kPixelFormat, std::string("RGB8")).ok());
  ASSERT_TRUE(source->SetControl(ControlId::kWidth, int64_t{256}).ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(NextFrame(*source, &frame).ok());
  EXPECT_EQ(frame.image.cols, 256);
  EXPECT_EQ(frame.image.type(), CV_8UC3);
}

TEST(AravisSourceTest, LockedExposureAndGainRefuseChangesAndStopAutoGain) {
  auto source = OpenSource("Fake_1");
  ASSERT_NE(source, nullptr);
  ASSERT_TRUE(source->SetControl(ControlId::kExposureUs, 12000.0).ok());
  ASSERT_TRUE(source->SetControl(ControlId::kGainDb, 3.0).ok());
  ArvCamera* camera = source->camera_for_testing();
  arv_camera_set_gain_auto(camera, ARV_AUTO_CONTINUOUS, nullptr);
  ASSERT_EQ(arv_camera_get_gain_auto(camera, nullptr), ARV_AUTO_CONTINUOUS);

  ASSERT_TRUE(source->LockControls({ControlId::kExposureUs, ControlId::kGainDb}).ok());
  EXPECT_EQ(arv_camera_get_gain_auto(camera, nullptr), ARV_AUTO_OFF);  // cannot drift
  EXPECT_NEAR(std::get<double>(source->locked_controls().at(ControlId::kExposureUs)), 12000.0, 1.0);
  EXPECT_NEAR(std::get<double>(source->locked_controls().at(ControlId::kGainDb)), 3.0, 1e-6);
  Status exposure = source->SetControl(ControlId::kExposureUs, 30000.0);
  EXPECT_EQ(exposure.code(), StatusCode::kBusy);
  EXPECT_NE(exposure.message().find("exposure_us"), std::string::npos);
  EXPECT_EQ(source->SetControl(ControlId::kGainDb, 5.0).code(), StatusCode::kBusy);
  EXPECT_NEAR(std::get<double>(*source->GetControl(ControlId::kExposureUs)), 12000.0, 1.0);
  EXPECT_TRUE(source->SetControl(ControlId::kFrameRate, 20.0).ok());  // not locked
}

TEST(AravisSourceTest, MissingDeviceIsNotFoundAndNamesTheId) {
  const std::string id = "viewsphere-missing-camera-" + std::to_string(getpid());
  AravisOptions options;
  options.device_id = id;
  AravisSource source(options);
  Status status = source.Open();
  EXPECT_EQ(status.code(), StatusCode::kNotFound) << status.ToString();
  EXPECT_NE(status.message().find(id), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("viewsphere cameras"), std::string::npos) << status.message();
  EXPECT_EQ(source.state(), SourceState::kClosed);
  options.device_id = "Fake_9";
  AravisSource missing_fake(options);
  EXPECT_EQ(missing_fake.Open().code(), StatusCode::kNotFound);
}

// interface= pins the search: the in-process fake is found on "Fake" and only
// there, and the error for another interface says where it is.
TEST(AravisSourceTest, PinnedInterfaceFindsTheFakeOnlyOnItsOwn) {
  {
    auto source = OpenSource("Fake_1?interface=Fake");
    ASSERT_NE(source, nullptr);
    EXPECT_EQ(source->Info().uri, "aravis:Fake_1?interface=Fake");
    EXPECT_EQ(source->Info().model, "Aravis Fake");
    StreamConfig config = MakeConfig(320, 240, PixelFormat::kGray8, 30.0);
    ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
    ASSERT_TRUE(source->Start().ok());
    Frame frame;
    Status status = NextFrame(*source, &frame);
    EXPECT_TRUE(status.ok()) << status.ToString();
    EXPECT_EQ(frame.image.size(), cv::Size(320, 240));
  }
  {
    auto first = OpenSource("?interface=Fake");  // no id: the first camera on the interface
    ASSERT_NE(first, nullptr);
    EXPECT_EQ(first->Info().serial, "1");
  }
  for (const char* other : {"USB3Vision", "GigEVision"}) {
    const std::string uri = std::string("Fake_1?interface=") + other;
    AravisSource source(*AravisOptions::FromLocation(uri));
    Status status = source.Open();
    EXPECT_EQ(status.code(), StatusCode::kNotFound) << status.ToString();
    const std::string& message = status.message();
    EXPECT_TRUE(Contains(message, std::string("'Fake_1' not found on interface ") + other)) << message;
    EXPECT_TRUE(Contains(message, "aravis:" + uri)) << message;
    EXPECT_TRUE(Contains(message, "it is on interface Fake: use aravis:Fake_1?interface=Fake")) << message;
    EXPECT_EQ(source.state(), SourceState::kClosed);
  }
  AravisSource missing(*AravisOptions::FromLocation("Fake_9?interface=Fake"));
  Status status = missing.Open();
  EXPECT_EQ(status.code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(status.message(), "'Fake_9' not found on interface Fake")) << status.message();
  EXPECT_TRUE(Contains(status.message(), "Fake_1")) << status.message();  // what the interface does list
}

TEST(AravisGigETest, StreamsWithPacketSizeByAddressAndIdAndRefusesSecondController) {
  StatusOr<std::unique_ptr<FakeGvCamera>> fake = FakeGvCamera::Start(FakeGvCamera::UniqueSerial());
  ASSERT_TRUE(fake.ok()) << fake.status().ToString();

  auto source = OpenSource("127.0.0.1?packet_size=8000");
  ASSERT_NE(source, nullptr);
  EXPECT_EQ(source->Info().serial, (*fake)->serial());
  StreamConfig config = MakeConfig(640, 480, PixelFormat::kBayerRG8, 30.0);
  std::string message;
  ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kValid) << message;
  EXPECT_EQ(arv_camera_gv_get_packet_size(source->camera_for_testing(), nullptr), 8000u);

  // The camera's control channel is taken: a second controller is refused.
  AravisSource second(*AravisOptions::FromLocation("127.0.0.1"));
  Status busy = second.Open();
  EXPECT_EQ(busy.code(), StatusCode::kBusy) << busy.ToString();

  ASSERT_TRUE(source->Start().ok());
  for (int i = 0; i < 5; ++i) {
    Frame frame;
    Status status = NextFrame(*source, &frame);
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_EQ(frame.image.size(), cv::Size(640, 480));
    EXPECT_EQ(frame.image.type(), CV_8UC3);
    EXPECT_EQ(frame.copies, 1);
  }
  source->Close();

  // A packet size beyond the camera's bounds is clamped and reported.
  source = OpenSource("127.0.0.1?packet_size=20000");
  ASSERT_NE(source, nullptr);
  ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_NE(message.find("packet_size 20000"), std::string::npos) << message;
  EXPECT_LT(arv_camera_gv_get_packet_size(source->camera_for_testing(), nullptr), 20000u);
  source->Close();

  // By device id (as `viewsphere cameras` lists it), frames flow too.
  source = OpenSource((*fake)->device_id());
  ASSERT_NE(source, nullptr);
  ASSERT_EQ(source->Configure(&config, &message), ConfigStatus::kValid) << message;
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  Status status = NextFrame(*source, &frame);
  EXPECT_TRUE(status.ok()) << status.ToString();
}

// address= opens that address directly (or searches a subnet), interface=
// GigEVision searches GigE Vision only; a camera elsewhere is named.
TEST(AravisGigETest, AddressAndInterfacePinTheLoopbackCamera) {
  StatusOr<std::unique_ptr<FakeGvCamera>> fake = FakeGvCamera::Start(FakeGvCamera::UniqueSerial());
  ASSERT_TRUE(fake.ok()) << fake.status().ToString();
  const std::string id = (*fake)->device_id();
  for (const std::string& location :
       {std::string("?address=127.0.0.1"), id + "?address=127.0.0.1", id + "?address=127.0.0.0/8",
        id + "?interface=GigEVision", std::string("?interface=GigEVision&address=127.0.0.1/32")}) {
    SCOPED_TRACE(location);
    auto source = OpenSource(location);
    ASSERT_NE(source, nullptr);
    EXPECT_EQ(source->Info().serial, (*fake)->serial());
    StreamConfig config = MakeConfig(320, 240, PixelFormat::kGray8, 30.0);
    ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
    ASSERT_TRUE(source->Start().ok());
    Frame frame;
    Status status = NextFrame(*source, &frame);
    EXPECT_TRUE(status.ok()) << status.ToString();
    source->Close();
  }

  struct Refusal {
    std::string location;
    std::vector<std::string> says;
  };
  for (const Refusal& r : std::vector<Refusal>{
           {"Other-Camera-1?address=127.0.0.1",
            {"the Aravis camera at 127.0.0.1 is", "serial " + (*fake)->serial(), "not 'Other-Camera-1'"}},
           {id + "?address=10.255.0.0/16",
            {"'" + id + "' not found on interface GigEVision in subnet 10.255.0.0/16", "it is at address 127.0.0.1"}},
           {id + "?interface=USB3Vision",
            {"'" + id + "' not found on interface USB3Vision",
             "it is on interface GigEVision: use aravis:" + id + "?interface=GigEVision"}},
       }) {
    AravisSource source(*AravisOptions::FromLocation(r.location));
    Status status = source.Open();
    EXPECT_EQ(status.code(), StatusCode::kNotFound) << r.location << ": " << status.ToString();
    for (const std::string& part : r.says) EXPECT_TRUE(Contains(status.message(), part)) << status.message();
    EXPECT_TRUE(Contains(status.message(), "aravis:" + r.location)) << status.message();
  }
  // Nothing answers at an unused loopback address.
  AravisSource nobody(*AravisOptions::FromLocation("?address=127.0.0.2"));
  Status status = nobody.Open();
  EXPECT_EQ(status.code(), StatusCode::kNotFound) << status.ToString();
  EXPECT_TRUE(Contains(status.message(), "127.0.0.2")) << status.message();
}

TEST(AravisGigETest, KilledCameraIsDeviceLostWithoutCrash) {
  StatusOr<std::unique_ptr<FakeGvCamera>> fake = FakeGvCamera::Start(FakeGvCamera::UniqueSerial());
  ASSERT_TRUE(fake.ok()) << fake.status().ToString();
  auto source = OpenSource("127.0.0.1?packet_size=8000&probe_ms=1000");
  ASSERT_NE(source, nullptr);
  StreamConfig config = MakeConfig(640, 480, PixelFormat::kGray8, 30.0);
  ASSERT_EQ(source->Configure(&config), ConfigStatus::kValid);
  ASSERT_TRUE(source->Start().ok());
  for (int i = 0; i < 5; ++i) {
    Frame frame;
    Status status = NextFrame(*source, &frame);
    ASSERT_TRUE(status.ok()) << status.ToString();
  }

  (*fake)->Kill();
  auto killed_at = Clock::now();
  Status status;
  while (Clock::now() - killed_at < std::chrono::seconds(15)) {
    Frame frame;
    status = source->Next(&frame, milliseconds(250));
    if (status.ok() || status.code() == StatusCode::kTimeout) continue;
    break;
  }
  double seconds = std::chrono::duration<double>(Clock::now() - killed_at).count();
  ASSERT_EQ(status.code(), StatusCode::kDeviceLost) << status.ToString() << " after " << seconds << " s";
  EXPECT_NE(status.message().find("127.0.0.1"), std::string::npos) << status.message();
  EXPECT_NE(status.message().find("reopen"), std::string::npos) << status.message();
  EXPECT_EQ(source->state(), SourceState::kError);
  Frame frame;
  EXPECT_EQ(source->Next(&frame, milliseconds(10)).code(), StatusCode::kDeviceLost);  // sticky
  EXPECT_EQ(source->SetControl(ControlId::kExposureUs, 1000.0).code(), StatusCode::kDeviceLost);
  auto close_start = Clock::now();
  source->Close();
  EXPECT_EQ(source->state(), SourceState::kClosed);
  double close_seconds = std::chrono::duration<double>(Clock::now() - close_start).count();
  EXPECT_LT(close_seconds, 2.0);  // the dead device's slow release runs in the background
  std::printf("device lost reported %.1f s after the kill (%s); Close() took %.2f s\n", seconds,
              status.message().c_str(), close_seconds);
}

}  // namespace
}  // namespace viewsphere
