#include "capture/video_source.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "capture/source_registry.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

// Frame `k` of the test video: smooth texture with a bright square that moves.
cv::Mat VideoFrame(int k, int width = 160, int height = 120) {
  cv::Mat frame(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      frame.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uchar>(x * 255 / width), static_cast<uchar>(y * 255 / height),
                                            static_cast<uchar>(128 + 60 * std::sin((x + y) * 0.1)));
  cv::rectangle(frame, cv::Rect(5 + 6 * k, 40, 20, 20), cv::Scalar(255, 255, 255), cv::FILLED);
  return frame;
}

// An unopened video source for `location` (the URI after "video:").
std::unique_ptr<FrameSource> Video(const std::string& location) {
  StatusOr<std::unique_ptr<FrameSource>> source = MakeVideoBackend().create(location);
  EXPECT_TRUE(source.ok()) << source.status().ToString();
  return source.ok() ? std::move(*source) : nullptr;
}

class VideoSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = (fs::path(::testing::TempDir()) / "video_source_XXXXXX").string();
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Writes `count` frames as MJPG in AVI (needs no extra codecs).
  std::string WriteVideo(const std::string& name, int count, double fps) {
    const std::string path = (fs::path(dir_) / name).string();
    cv::VideoWriter writer(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                           cv::Size(160, 120));
    EXPECT_TRUE(writer.isOpened()) << "this OpenCV build cannot write MJPG/AVI to " << path;
    for (int k = 0; k < count; ++k) writer.write(VideoFrame(k));
    writer.release();
    return path;
  }
  std::unique_ptr<FrameSource> Start(const std::string& location) {
    StatusOr<std::unique_ptr<FrameSource>> source = MakeBuiltinRegistry().Create("video:" + location);
    EXPECT_TRUE(source.ok()) << source.status().ToString();
    if (!source.ok()) return nullptr;
    Status open = (*source)->Open();
    EXPECT_TRUE(open.ok()) << open.ToString();
    if (!open.ok()) return nullptr;
    StreamConfig config;
    std::string message;
    EXPECT_EQ((*source)->Configure(&config, &message), ConfigStatus::kValid) << message;
    EXPECT_TRUE((*source)->Start().ok());
    return std::move(*source);
  }

  std::string dir_;
};

TEST_F(VideoSourceTest, ReadsBackEveryFrameWithTimestamps) {
  const std::string path = WriteVideo("walk.avi", 20, 10.0);
  std::unique_ptr<FrameSource> source = Start(path);
  ASSERT_TRUE(source);
  EXPECT_EQ(source->config().width, 160);
  EXPECT_EQ(source->config().height, 120);
  EXPECT_EQ(source->config().pixel_format, PixelFormat::kBGR8);
  std::vector<int64_t> timestamps;
  Frame frame;
  Status status;
  while ((status = source->Next(&frame, milliseconds(5000))).ok()) {
    const int k = static_cast<int>(timestamps.size());
    ASSERT_EQ(frame.image.size(), cv::Size(160, 120));
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    EXPECT_EQ(frame.sequence, static_cast<uint64_t>(k));
    EXPECT_EQ(frame.copies, 1);
    EXPECT_EQ(frame.source_name, "walk.avi");
    EXPECT_EQ(frame.source_format, PixelFormat::kMJPEG);
    const double mean_error = cv::norm(frame.image, VideoFrame(k), cv::NORM_L1) / frame.image.total() / 3;
    EXPECT_LT(mean_error, 6.0) << "frame " << k;
    // The moving square sits where frame k put it, not where k+1 would.
    EXPECT_LT(mean_error, cv::norm(frame.image, VideoFrame(k + 1), cv::NORM_L1) / frame.image.total() / 3);
    timestamps.push_back(frame.timestamp_ns);
  }
  EXPECT_EQ(status.code(), StatusCode::kEndOfStream) << status.ToString();
  EXPECT_NE(status.message().find("walk.avi"), std::string::npos);
  ASSERT_EQ(timestamps.size(), 20u);
  EXPECT_EQ(timestamps[0], 0);
  for (size_t i = 1; i < timestamps.size(); ++i) {
    EXPECT_GT(timestamps[i], timestamps[i - 1]);
    EXPECT_NEAR(static_cast<double>(timestamps[i] - timestamps[i - 1]), 1e8, 2e6);  // 10 fps
  }
  EXPECT_EQ(source->Stats().delivered, 20u);
  EXPECT_EQ(source->Next(&frame, milliseconds(100)).code(), StatusCode::kEndOfStream);
}

TEST_F(VideoSourceTest, RealTimeFollowsTheVideoRate) {
  const std::string path = WriteVideo("fast.avi", 10, 40.0);
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<FrameSource> source = Start(path + "?realtime=1");
  ASSERT_TRUE(source);
  EXPECT_NEAR(source->config().frame_rate, 40.0, 0.01);
  int count = 0;
  Frame frame;
  while (source->Next(&frame, milliseconds(5000)).ok()) ++count;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(count, 10);
  EXPECT_GE(elapsed, 0.22);  // 9 intervals of 25 ms
  EXPECT_LT(elapsed, 3.0);
}

TEST_F(VideoSourceTest, LoopKeepsTimestampsIncreasingAndRestartReplays) {
  const std::string path = WriteVideo("short.avi", 3, 10.0);
  std::unique_ptr<FrameSource> source = Start(path + "?loop=1");
  ASSERT_TRUE(source);
  int64_t previous = -1;
  for (int i = 0; i < 8; ++i) {
    Frame frame;
    Status status = source->Next(&frame, milliseconds(5000));
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_GT(frame.timestamp_ns, previous);
    previous = frame.timestamp_ns;
    EXPECT_LT(cv::norm(frame.image, VideoFrame(i % 3), cv::NORM_L1) / frame.image.total() / 3, 6.0) << i;
  }
  ASSERT_TRUE(source->Stop().ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  EXPECT_EQ(frame.sequence, 0u);
  EXPECT_EQ(frame.timestamp_ns, 0);
}

TEST_F(VideoSourceTest, MissingOrUndecodableFileFailsOpenNamingIt) {
  const std::string missing = dir_ + "/nothing_here.mp4";
  std::unique_ptr<FrameSource> source = Video(missing);
  Status open = source->Open();
  EXPECT_EQ(open.code(), StatusCode::kNotFound);
  EXPECT_NE(open.message().find(missing), std::string::npos) << open.message();

  const std::string text = dir_ + "/notes.avi";
  std::ofstream(text) << "this is not a video\n";
  std::unique_ptr<FrameSource> bogus = Video(text);
  open = bogus->Open();
  EXPECT_EQ(open.code(), StatusCode::kCorrupt);
  EXPECT_NE(open.message().find(text), std::string::npos) << open.message();

  std::unique_ptr<FrameSource> folder = Video(dir_);
  EXPECT_EQ(folder->Open().code(), StatusCode::kNotFound);
}

TEST_F(VideoSourceTest, ConfigureReportsTheVideoSize) {
  const std::string path = WriteVideo("walk.avi", 2, 10.0);
  std::unique_ptr<FrameSource> source = Video(path);
  ASSERT_TRUE(source->Open().ok());
  StreamConfig config;
  config.width = 640;
  config.height = 480;
  config.pixel_format = PixelFormat::kGray8;
  std::string message;
  EXPECT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_EQ(config.width, 160);
  EXPECT_EQ(config.height, 120);
  EXPECT_EQ(config.pixel_format, PixelFormat::kBGR8);
  EXPECT_NE(message.find("160x120"), std::string::npos) << message;
}

TEST(VideoLocationTest, ParsesQueryKeys) {
  std::string path;
  StatusOr<VideoSourceOptions> options = ParseVideoLocation("/v/a.mp4?realtime=1&loop=yes", &path);
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  EXPECT_EQ(path, "/v/a.mp4");
  EXPECT_TRUE(options->real_time);
  EXPECT_TRUE(options->loop);
  EXPECT_EQ(options->api, "ffmpeg");
  EXPECT_EQ(ParseVideoLocation("/v/a.mp4?speed=2", &path).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseVideoLocation("/v/a.mp4?api=gstreamer", &path).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseVideoLocation("/v/a.mp4?fps=2&realtime=1", &path).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseVideoLocation("", &path).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace viewsphere
