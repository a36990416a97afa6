#include "capture/folder_source.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/exif.h"
#include "capture/source_registry.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

const std::string kKermitDir = VIEWSPHERE_SOURCE_DIR "/../shared/datasets/bundler_kermit";

// An unopened folder source for `location` (the URI after "folder:").
std::unique_ptr<FrameSource> Folder(const std::string& location) {
  StatusOr<std::unique_ptr<FrameSource>> source = MakeFolderBackend().create(location);
  EXPECT_TRUE(source.ok()) << source.status().ToString();
  return source.ok() ? std::move(*source) : nullptr;
}

class FolderSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = (fs::path(::testing::TempDir()) / "folder_source_XXXXXX").string();
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A textured 64x48 frame whose top-left pixel encodes `index` (exact in lossless formats).
  static cv::Mat TestImage(int index, int width = 64, int height = 48) {
    cv::Mat image(height, width, CV_8UC3);
    cv::RNG rng(1000 + index);
    rng.fill(image, cv::RNG::UNIFORM, 0, 255);
    cv::GaussianBlur(image, image, cv::Size(3, 3), 0);
    image.at<cv::Vec3b>(0, 0) = cv::Vec3b(static_cast<uchar>(index), static_cast<uchar>(index), 7);
    return image;
  }
  std::string Write(const std::string& name, const cv::Mat& image) const {
    const std::string path = (fs::path(dir_) / name).string();
    EXPECT_TRUE(cv::imwrite(path, image)) << path;
    return path;
  }
  std::vector<uint8_t> Encode(const std::string& ext, const cv::Mat& image) const {
    std::vector<uint8_t> bytes;
    EXPECT_TRUE(cv::imencode(ext, image, bytes));
    return bytes;
  }
  void WriteBytes(const std::string& name, const std::vector<uint8_t>& bytes) const {
    std::ofstream out(fs::path(dir_) / name, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  }
  void WriteText(const std::string& name, const std::string& text) const {
    std::ofstream out(fs::path(dir_) / name);
    out << text;
  }
  // Opens, configures and starts a folder source for `dir_` with `query`.
  std::unique_ptr<FrameSource> Start(const std::string& query = "", int buffer_count = 4) {
    StatusOr<std::unique_ptr<FrameSource>> source = MakeFolderBackend().create(dir_ + query);
    EXPECT_TRUE(source.ok()) << source.status().ToString();
    if (!source.ok()) return nullptr;
    Status open = (*source)->Open();
    EXPECT_TRUE(open.ok()) << open.ToString();
    StreamConfig config;
    config.buffer_count = buffer_count;
    std::string message;
    EXPECT_NE((*source)->Configure(&config, &message), ConfigStatus::kInvalid) << message;
    Status start = (*source)->Start();
    EXPECT_TRUE(start.ok()) << start.ToString();
    return std::move(*source);
  }

  std::string dir_;
};

TEST(NaturalLessTest, DigitRunsCompareByValue) {
  EXPECT_TRUE(NaturalLess("frame_2.jpg", "frame_10.jpg"));
  EXPECT_FALSE(NaturalLess("frame_10.jpg", "frame_2.jpg"));
  EXPECT_TRUE(NaturalLess("a9", "b1"));
  EXPECT_TRUE(NaturalLess("img", "img1"));
  EXPECT_TRUE(NaturalLess("Frame_3", "frame_4"));  // letters compare without case
  EXPECT_TRUE(NaturalLess("x_99_y", "x_100_a"));
  // Naturally equal names still order strictly one way.
  EXPECT_NE(NaturalLess("f01", "f1"), NaturalLess("f1", "f01"));
  EXPECT_FALSE(NaturalLess("same", "same"));
}

TEST(FolderLocationTest, ParsesQueryKeys) {
  std::string dir;
  StatusOr<FolderSourceOptions> options = ParseFolderLocation("/data/walk?fps=5&loop=1&max_pixels=1000", &dir);
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  EXPECT_EQ(dir, "/data/walk");
  EXPECT_DOUBLE_EQ(options->fps, 5.0);
  EXPECT_TRUE(options->loop);
  EXPECT_FALSE(options->real_time);
  EXPECT_EQ(options->max_pixels, 1000);
  EXPECT_EQ(options->manifest, "frames.json");

  options = ParseFolderLocation("/data/walk", &dir);
  ASSERT_TRUE(options.ok());
  EXPECT_EQ(options->fps, 0.0);
  EXPECT_FALSE(options->loop);

  EXPECT_EQ(ParseFolderLocation("/d?speed=2", &dir).status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(ParseFolderLocation("/d?speed=2", &dir).status().message().find("fps, realtime, loop"),
            std::string::npos);
  EXPECT_EQ(ParseFolderLocation("/d?fps=fast", &dir).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseFolderLocation("/d?fps=-1", &dir).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseFolderLocation("/d?realtime=1&fps=3", &dir).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseFolderLocation("/d?loop=maybe", &dir).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseFolderLocation("/d?fps", &dir).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseFolderLocation("/d?fps=1&fps=2", &dir).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseFolderLocation("?fps=1", &dir).status().code(), StatusCode::kInvalidArgument);
}

TEST(ProbeImageHeaderTest, ReadsRealCameraJpegHeader) {
  std::ifstream in(kKermitDir + "/kermit000.jpg", std::ios::binary);
  ASSERT_TRUE(in) << "dataset missing: " << kKermitDir;
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  StatusOr<ImageHeader> header = ProbeImageHeader(bytes, "kermit000.jpg");
  ASSERT_TRUE(header.ok()) << header.status().ToString();
  EXPECT_EQ(header->format, "jpeg");
  EXPECT_EQ(header->width, 640);
  EXPECT_EQ(header->height, 480);
  // Without its end-of-image marker the same file is truncated.
  bytes.resize(bytes.size() - 2);
  StatusOr<ImageHeader> cut = ProbeImageHeader(bytes, "kermit000.jpg");
  EXPECT_EQ(cut.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(cut.status().message().find("truncated"), std::string::npos);
}

TEST(DecodeImageIntoTest, DecodesInPlaceOrReportsFailure) {
  cv::Mat image(48, 64, CV_8UC3);
  cv::randu(image, 0, 255);
  std::vector<uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", image, png));
  cv::Mat target(48, 64, CV_8UC3, cv::Scalar(1, 2, 3));
  cv::Mat decoded = DecodeImageInto(png.data(), png.size(), cv::IMREAD_COLOR, target, nullptr);
  EXPECT_EQ(decoded.data, target.data);  // no copy
  EXPECT_EQ(cv::norm(target, image, cv::NORM_INF), 0.0);

  cv::Mat small(10, 10, CV_8UC3, cv::Scalar(9, 9, 9));
  decoded = DecodeImageInto(png.data(), png.size(), cv::IMREAD_COLOR, small, nullptr);
  EXPECT_NE(decoded.data, small.data);  // other geometry: new memory, target untouched
  EXPECT_EQ(cv::norm(decoded, image, cv::NORM_INF), 0.0);
  EXPECT_EQ(small.at<cv::Vec3b>(0, 0), cv::Vec3b(9, 9, 9));

  std::vector<uint8_t> cut(png.begin(), png.begin() + 30);  // fails in the header
  EXPECT_TRUE(DecodeImageInto(cut.data(), cut.size(), cv::IMREAD_COLOR, target, nullptr).empty());
  const std::string text = "not an image at all";
  EXPECT_TRUE(DecodeImageInto(reinterpret_cast<const uint8_t*>(text.data()), text.size(), cv::IMREAD_COLOR, target,
                              nullptr)
                  .empty());
}

TEST_F(FolderSourceTest, ReplaysImagesInNaturalNameOrderAcrossFormats) {
  Write("frame_10.png", TestImage(10));
  Write("frame_2.png", TestImage(2));
  Write("frame_1.PNG", TestImage(1));
  Write("Frame_3.tif", TestImage(3));
  Write("frame_4.bmp", TestImage(4));
  Write("frame_5.ppm", TestImage(5));
  Write("frame_6.jpg", TestImage(6));
  WriteText("notes.txt", "not an image");
  Write(".hidden_0.png", TestImage(0));
  std::unique_ptr<FrameSource> source = Start();
  ASSERT_TRUE(source);
  const std::vector<std::string> expected = {"frame_1.PNG", "frame_2.png", "Frame_3.tif", "frame_4.bmp",
                                             "frame_5.ppm", "frame_6.jpg", "frame_10.png"};
  const std::vector<int> index = {1, 2, 3, 4, 5, 6, 10};
  for (size_t i = 0; i < expected.size(); ++i) {
    Frame frame;
    Status status = source->Next(&frame, milliseconds(5000));
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_EQ(frame.source_name, expected[i]);
    EXPECT_EQ(frame.sequence, i);
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    ASSERT_EQ(frame.image.size(), cv::Size(64, 48));
    EXPECT_EQ(frame.copies, 0);  // decoded straight into the pooled buffer
    if (expected[i].find(".jpg") == std::string::npos) {
      // Lossless formats round-trip exactly.
      EXPECT_EQ(cv::norm(frame.image, TestImage(index[i]), cv::NORM_INF), 0.0) << expected[i];
      EXPECT_EQ(frame.source_format, PixelFormat::kBGR8);
    } else {
      EXPECT_LT(cv::norm(frame.image, TestImage(index[i]), cv::NORM_L1) / frame.image.total() / 3, 12.0);
      EXPECT_EQ(frame.source_format, PixelFormat::kMJPEG);
    }
  }
  Frame frame;
  Status end = source->Next(&frame, milliseconds(5000));
  EXPECT_EQ(end.code(), StatusCode::kEndOfStream) << end.ToString();
  EXPECT_EQ(source->Next(&frame, milliseconds(100)).code(), StatusCode::kEndOfStream);  // stays ended
  EXPECT_EQ(source->Stats().delivered, expected.size());
  EXPECT_EQ(source->Stats().errors, 0u);
}

TEST_F(FolderSourceTest, ManifestGivesOrderAndTimestamps) {
  Write("a.png", TestImage(1));
  Write("b.png", TestImage(2));
  Write("c.png", TestImage(3));
  Write("unlisted.png", TestImage(4));
  WriteText("frames.json", R"([{"file": "c.png", "timestamp_s": 0.5},
                               {"file": "a.png", "timestamp_s": 1.0},
                               {"file": "b.png", "timestamp_s": 1.25}])");
  std::unique_ptr<FrameSource> source = Start();
  ASSERT_TRUE(source);
  const std::vector<std::pair<std::string, int64_t>> expected = {
      {"c.png", 500000000}, {"a.png", 1000000000}, {"b.png", 1250000000}};
  for (const auto& [name, timestamp_ns] : expected) {
    Frame frame;
    Status status = source->Next(&frame, milliseconds(5000));
    ASSERT_TRUE(status.ok()) << status.ToString();
    EXPECT_EQ(frame.source_name, name);
    EXPECT_EQ(frame.timestamp_ns, timestamp_ns);
  }
  Frame frame;
  EXPECT_EQ(source->Next(&frame, milliseconds(5000)).code(), StatusCode::kEndOfStream);
}

TEST_F(FolderSourceTest, RealTimeFollowsManifestTimestamps) {
  Write("a.png", TestImage(1));
  Write("b.png", TestImage(2));
  Write("c.png", TestImage(3));
  WriteText("frames.json", R"([{"file": "a.png", "timestamp_s": 10.0},
                               {"file": "b.png", "timestamp_s": 10.1},
                               {"file": "c.png", "timestamp_s": 10.3}])");
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<FrameSource> source = Start("?realtime=1");
  ASSERT_TRUE(source);
  std::vector<double> arrival_s;
  Frame frame;
  while (source->Next(&frame, milliseconds(5000)).ok())
    arrival_s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  ASSERT_EQ(arrival_s.size(), 3u);
  EXPECT_GE(arrival_s[1], 0.09);
  EXPECT_GE(arrival_s[2], 0.29);
  EXPECT_LT(arrival_s[2], 2.0);
  EXPECT_GE(arrival_s[2] - arrival_s[1], 0.15);
}

TEST_F(FolderSourceTest, BrokenManifestFailsOpenNamingIt) {
  Write("a.png", TestImage(1));
  WriteText("frames.json", "[{\"file\": \"a.png\", \"timestamp_s\": 0.0},");
  std::unique_ptr<FrameSource> source = Folder(dir_);
  Status open = source->Open();
  EXPECT_EQ(open.code(), StatusCode::kCorrupt);
  EXPECT_NE(open.message().find("frames.json"), std::string::npos) << open.message();

  WriteText("frames.json", R"([{"file": "missing.png", "timestamp_s": 0.0}])");
  open = source->Open();
  EXPECT_EQ(open.code(), StatusCode::kNotFound);
  EXPECT_NE(open.message().find("missing.png"), std::string::npos) << open.message();

  WriteText("frames.json", R"([{"file": "a.png", "timestamp_s": 2.0}, {"file": "a.png", "timestamp_s": 1.0}])");
  open = source->Open();
  EXPECT_EQ(open.code(), StatusCode::kCorrupt);
  EXPECT_NE(open.message().find("back in time"), std::string::npos) << open.message();

  // Naming a manifest that is not there is an error, not a silent fallback.
  fs::remove(fs::path(dir_) / "frames.json");
  std::unique_ptr<FrameSource> named = Folder(dir_ + "?manifest=list.json");
  open = named->Open();
  EXPECT_EQ(open.code(), StatusCode::kNotFound);
  EXPECT_NE(open.message().find("list.json"), std::string::npos);
}

TEST_F(FolderSourceTest, FixedFpsPacesDelivery) {
  for (int i = 0; i < 6; ++i) Write("f" + std::to_string(i) + ".png", TestImage(i));
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<FrameSource> source = Start("?fps=20");
  ASSERT_TRUE(source);
  EXPECT_DOUBLE_EQ(source->config().frame_rate, 20.0);
  std::vector<int64_t> timestamps;
  Frame frame;
  while (source->Next(&frame, milliseconds(5000)).ok()) timestamps.push_back(frame.timestamp_ns);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(timestamps.size(), 6u);
  for (size_t i = 0; i < timestamps.size(); ++i) EXPECT_EQ(timestamps[i], static_cast<int64_t>(i) * 50000000);
  EXPECT_GE(elapsed, 0.24);  // 5 intervals of 50 ms
  EXPECT_LT(elapsed, 3.0);
}

TEST_F(FolderSourceTest, CarriesExifOfEachFile) {
  std::vector<uint8_t> jpeg = Encode(".jpg", TestImage(1));
  ExifInfo exif;
  exif.make = "Canon";
  exif.model = "Canon PowerShot A10";
  exif.focal_length_mm = 5.4;
  exif.focal_plane_x_resolution = 1600.0;  // below 2147: see the report on exif.cc rationals
  exif.focal_plane_resolution_unit = 2;
  ASSERT_TRUE(WriteExifToBuffer(exif, &jpeg, "tagged.jpg").ok());
  WriteBytes("1_tagged.jpg", jpeg);
  Write("2_plain.jpg", TestImage(2));
  std::unique_ptr<FrameSource> source = Start();
  ASSERT_TRUE(source);
  Frame frame;
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  EXPECT_EQ(frame.source_name, "1_tagged.jpg");
  ASSERT_TRUE(frame.exif.has_value());
  EXPECT_EQ(frame.exif->model, "Canon PowerShot A10");
  ASSERT_TRUE(frame.exif->focal_length_mm.has_value());
  EXPECT_NEAR(*frame.exif->focal_length_mm, 5.4, 1e-6);
  EXPECT_NEAR(*frame.exif->focal_plane_x_resolution, 1600.0, 1e-6);
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  EXPECT_EQ(frame.source_name, "2_plain.jpg");
  EXPECT_FALSE(frame.exif.has_value());
}

TEST_F(FolderSourceTest, BadFilesAreReportedAndTheStreamContinues) {
  const cv::Mat good = TestImage(1);
  Write("frame_01.jpg", good);
  WriteBytes("frame_02.jpg", {});  // zero bytes
  std::vector<uint8_t> jpeg = Encode(".jpg", TestImage(3));
  WriteBytes("frame_03.jpg", std::vector<uint8_t>(jpeg.begin(), jpeg.begin() + jpeg.size() * 6 / 10));
  WriteText("frame_04.jpg", "this is a text file with an image extension\n");
  // A header claiming 65535x65535 pixels: must be refused before decoding.
  std::vector<uint8_t> huge = Encode(".jpg", TestImage(5));
  bool patched = false;
  for (size_t i = 2; i + 8 < huge.size() && !patched; ++i) {
    if (huge[i] == 0xFF && huge[i + 1] == 0xC0) {
      huge[i + 5] = huge[i + 6] = huge[i + 7] = huge[i + 8] = 0xFF;
      patched = true;
    }
  }
  ASSERT_TRUE(patched);
  WriteBytes("frame_05.jpg", huge);
  std::vector<uint8_t> png = Encode(".png", TestImage(6));
  WriteBytes("frame_06.png", std::vector<uint8_t>(png.begin(), png.begin() + png.size() / 2));
  Write("frame_07.jpg", TestImage(7));
  Write("frame_08.jpg", TestImage(8, 32, 24));  // a different size
  Write("frame_09.png", TestImage(9));

  std::unique_ptr<FrameSource> source = Start();
  ASSERT_TRUE(source);
  struct Expected {
    std::string name;
    StatusCode code;
    std::string words;
  };
  const std::vector<Expected> expected = {
      {"frame_01.jpg", StatusCode::kOk, ""},
      {"frame_02.jpg", StatusCode::kCorrupt, "empty"},
      {"frame_03.jpg", StatusCode::kCorrupt, "truncated"},
      {"frame_04.jpg", StatusCode::kCorrupt, "not a JPEG"},
      {"frame_05.jpg", StatusCode::kCorrupt, "max_pixels"},
      {"frame_06.png", StatusCode::kCorrupt, "truncated"},
      {"frame_07.jpg", StatusCode::kOk, ""},
      {"frame_08.jpg", StatusCode::kInvalidArgument, "32x24"},
      {"frame_09.png", StatusCode::kOk, ""},
  };
  for (const Expected& e : expected) {
    Frame frame;
    Status status = source->Next(&frame, milliseconds(5000));
    ASSERT_EQ(status.code(), e.code) << e.name << ": " << status.ToString();
    if (e.code == StatusCode::kOk) {
      EXPECT_EQ(frame.source_name, e.name);
      EXPECT_FALSE(frame.image.empty());
      continue;
    }
    EXPECT_NE(status.message().find(e.name), std::string::npos) << status.message();
    EXPECT_NE(status.message().find(e.words), std::string::npos) << status.message();
    if (e.code == StatusCode::kCorrupt) {
      EXPECT_NE(status.message().find("remove or replace it"), std::string::npos) << status.message();
    }
    EXPECT_TRUE(frame.image.empty());
  }
  Frame frame;
  EXPECT_EQ(source->Next(&frame, milliseconds(5000)).code(), StatusCode::kEndOfStream);
  EXPECT_EQ(source->Stats().errors, 6u);
  EXPECT_EQ(source->Stats().delivered, 3u);
}

// Issue 13 item 5: EXIF that makes Exiv2 throw a std::exception (not an
// Exiv2::AnyError) costs that file its EXIF, never the replay: the frame's
// pixels are delivered without EXIF, the error naming the file is in its
// metadata, and the files after it replay.
TEST_F(FolderSourceTest, ExifThatMakesExiv2ThrowCostsOnlyThatFilesExif) {
  std::ifstream in(VIEWSPHERE_SOURCE_DIR "/fixtures/fuzz/exif/regressions/exiv2_canon_afinfo_out_of_range.jpg",
                   std::ios::binary);
  const std::vector<uint8_t> hostile((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // Its APP1 (EXIF) segment follows SOI; moved into a frame of the folder's size.
  ASSERT_GT(hostile.size(), 6u);
  ASSERT_EQ(hostile[2], 0xFF);
  ASSERT_EQ(hostile[3], 0xE1);
  const size_t app1_bytes = 2 + ((size_t{hostile[4]} << 8) | hostile[5]);
  ASSERT_LE(2 + app1_bytes, hostile.size());
  std::vector<uint8_t> jpeg = Encode(".jpg", TestImage(2));
  jpeg.insert(jpeg.begin() + 2, hostile.begin() + 2, hostile.begin() + 2 + static_cast<std::ptrdiff_t>(app1_bytes));
  ASSERT_FALSE(ReadExifFromBuffer(jpeg, "frame_02.jpg").ok());
  Write("frame_01.jpg", TestImage(1));
  WriteBytes("frame_02.jpg", jpeg);
  Write("frame_03.jpg", TestImage(3));

  std::unique_ptr<FrameSource> source = Start();
  ASSERT_TRUE(source);
  for (const char* name : {"frame_01.jpg", "frame_02.jpg", "frame_03.jpg"}) {
    Frame frame;
    const Status status = source->Next(&frame, milliseconds(5000));
    ASSERT_TRUE(status.ok()) << name << ": " << status.ToString();
    EXPECT_EQ(frame.source_name, name);
    EXPECT_EQ(frame.image.size(), cv::Size(64, 48));
    EXPECT_FALSE(frame.exif.has_value());
    const auto error = frame.metadata.find("exif_error");
    if (std::string(name) == "frame_02.jpg") {
      ASSERT_NE(error, frame.metadata.end());
      EXPECT_NE(error->second.find("cannot read EXIF of"), std::string::npos) << error->second;
      EXPECT_NE(error->second.find("frame_02.jpg"), std::string::npos) << error->second;
    } else {
      EXPECT_EQ(error, frame.metadata.end());
    }
  }
  Frame frame;
  EXPECT_EQ(source->Next(&frame, milliseconds(5000)).code(), StatusCode::kEndOfStream);
  EXPECT_EQ(source->Stats().delivered, 3u);
  EXPECT_EQ(source->Stats().errors, 0u);
}

TEST_F(FolderSourceTest, OversizedFileIsRefusedUnread) {
  Write("frame_1.png", TestImage(1));
  Write("frame_2.png", TestImage(2));
  fs::resize_file(fs::path(dir_) / "frame_2.png", 40u << 20);  // sparse: 40 MiB without using the disk
  Write("frame_3.png", TestImage(3));
  std::unique_ptr<FrameSource> source = Start("?max_pixels=100000");
  ASSERT_TRUE(source);
  Frame frame;
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  Status status = source->Next(&frame, milliseconds(5000));
  EXPECT_EQ(status.code(), StatusCode::kCorrupt);
  EXPECT_NE(status.message().find("frame_2.png is 40 MiB"), std::string::npos) << status.message();
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  EXPECT_EQ(frame.source_name, "frame_3.png");
}

TEST_F(FolderSourceTest, MissingOrEmptyFolderFailsOpen) {
  const std::string missing = dir_ + "/no_such_folder";
  std::unique_ptr<FrameSource> source = Folder(missing);
  Status open = source->Open();
  EXPECT_EQ(open.code(), StatusCode::kNotFound);
  EXPECT_NE(open.message().find(missing), std::string::npos) << open.message();
  EXPECT_EQ(source->state(), SourceState::kClosed);

  WriteText("readme.txt", "no images here");
  std::unique_ptr<FrameSource> empty = Folder(dir_);
  open = empty->Open();
  EXPECT_EQ(open.code(), StatusCode::kNotFound);
  EXPECT_NE(open.message().find(dir_), std::string::npos) << open.message();
  EXPECT_NE(open.message().find("no image files"), std::string::npos) << open.message();

  // Only broken images: nothing fixes the size, so Open fails as corrupt.
  WriteText("frame_1.jpg", "garbage");
  open = empty->Open();
  EXPECT_EQ(open.code(), StatusCode::kCorrupt);
  EXPECT_NE(open.message().find("frame_1.jpg"), std::string::npos) << open.message();

  // realtime=1 without a manifest is refused up front.
  Write("frame_2.png", TestImage(2));
  std::unique_ptr<FrameSource> realtime = Folder(dir_ + "?realtime=1");
  open = realtime->Open();
  EXPECT_EQ(open.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(open.message().find("frames.json"), std::string::npos) << open.message();
}

TEST_F(FolderSourceTest, ReadAheadIsBoundedByBufferCount) {
  for (int i = 1; i <= 10; ++i) Write("frame_" + std::to_string(i) + ".png", TestImage(i));
  auto source_or = MakeFolderBackend().create(dir_);
  ASSERT_TRUE(source_or.ok());
  auto* folder = static_cast<FolderSource*>(source_or->get());
  ASSERT_TRUE(folder->Open().ok());
  StreamConfig config;
  config.buffer_count = 3;
  ASSERT_EQ(folder->Configure(&config), ConfigStatus::kValid);
  ASSERT_TRUE(folder->Start().ok());
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_EQ(folder->decoded_count(), 3u);  // decoded ahead, then waiting for a free buffer

  Frame held[3];
  for (Frame& frame : held) ASSERT_TRUE(folder->Next(&frame, milliseconds(5000)).ok());
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_EQ(folder->decoded_count(), 3u);  // the app holds every buffer
  Frame next;
  EXPECT_EQ(folder->Next(&next, milliseconds(100)).code(), StatusCode::kTimeout);
  EXPECT_NE(held[0].image.data, held[1].image.data);

  const uchar* released = held[0].image.data;
  held[0] = Frame();  // give one buffer back
  ASSERT_TRUE(folder->Next(&next, milliseconds(5000)).ok());
  EXPECT_EQ(next.source_name, "frame_4.png");
  EXPECT_EQ(next.image.data, released);  // the pooled buffer is reused, not reallocated
  EXPECT_EQ(cv::norm(next.image, TestImage(4), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(held[1].image, TestImage(2), cv::NORM_INF), 0.0);  // held frames stay intact
}

TEST_F(FolderSourceTest, LoopRestartsAndStopStartReplaysFromTheFirstFile) {
  Write("a.png", TestImage(1));
  Write("b.png", TestImage(2));
  std::unique_ptr<FrameSource> source = Start("?loop=1");
  ASSERT_TRUE(source);
  std::vector<std::string> names;
  std::vector<uint64_t> sequences;
  for (int i = 0; i < 5; ++i) {
    Frame frame;
    ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
    names.push_back(frame.source_name);
    sequences.push_back(frame.sequence);
  }
  EXPECT_EQ(names, (std::vector<std::string>{"a.png", "b.png", "a.png", "b.png", "a.png"}));
  EXPECT_EQ(sequences, (std::vector<uint64_t>{0, 1, 2, 3, 4}));
  ASSERT_TRUE(source->Stop().ok());
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  EXPECT_EQ(frame.source_name, "a.png");
  EXPECT_EQ(frame.sequence, 0u);
  source->Close();
  EXPECT_EQ(source->state(), SourceState::kClosed);
}

TEST_F(FolderSourceTest, ConfigureReportsFixedSizeAndHonoursMono) {
  Write("a.jpg", TestImage(1));
  std::unique_ptr<FrameSource> source = Folder(dir_);
  ASSERT_TRUE(source->Open().ok());
  StreamConfig config;
  config.width = 1920;
  config.height = 1080;
  config.pixel_format = PixelFormat::kGray8;
  std::string message;
  EXPECT_EQ(source->Configure(&config, &message), ConfigStatus::kAdjusted);
  EXPECT_EQ(config.width, 64);
  EXPECT_EQ(config.height, 48);
  EXPECT_NE(message.find("64x48"), std::string::npos) << message;
  EXPECT_NE(message.find("a.jpg"), std::string::npos) << message;
  ASSERT_TRUE(source->Start().ok());
  Frame frame;
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  EXPECT_EQ(frame.image.type(), CV_8UC1);
  cv::Mat expected;
  cv::cvtColor(TestImage(1), expected, cv::COLOR_BGR2GRAY);
  EXPECT_LT(cv::norm(frame.image, expected, cv::NORM_L1) / frame.image.total(), 12.0);
  StatusOr<ControlValue> width = source->GetControl(ControlId::kWidth);
  ASSERT_TRUE(width.ok());
  EXPECT_EQ(std::get<int64_t>(*width), 64);
}

TEST_F(FolderSourceTest, GreyImagesReplayAsMono8) {
  cv::Mat grey;
  cv::cvtColor(TestImage(1), grey, cv::COLOR_BGR2GRAY);
  Write("g.png", grey);
  std::unique_ptr<FrameSource> source = Start();
  ASSERT_TRUE(source);
  EXPECT_EQ(source->config().pixel_format, PixelFormat::kGray8);
  Frame frame;
  ASSERT_TRUE(source->Next(&frame, milliseconds(5000)).ok());
  ASSERT_EQ(frame.image.type(), CV_8UC1);
  EXPECT_EQ(cv::norm(frame.image, grey, cv::NORM_INF), 0.0);
}

TEST_F(FolderSourceTest, ReplaysARealDatasetWithItsExif) {
  StatusOr<std::unique_ptr<FrameSource>> source = MakeBuiltinRegistry().Create("folder:" + kKermitDir);
  ASSERT_TRUE(source.ok()) << source.status().ToString();
  ASSERT_TRUE((*source)->Open().ok());
  StreamConfig config;
  ASSERT_EQ((*source)->Configure(&config), ConfigStatus::kValid);
  EXPECT_EQ(config.width, 640);
  EXPECT_EQ(config.height, 480);
  ASSERT_TRUE((*source)->Start().ok());
  int count = 0;
  Frame frame;
  Status status;
  while ((status = (*source)->Next(&frame, milliseconds(5000))).ok()) {
    EXPECT_EQ(frame.source_name, "kermit" + std::string(count < 10 ? "00" : "0") + std::to_string(count) + ".jpg");
    ASSERT_TRUE(frame.exif.has_value());
    EXPECT_TRUE(frame.exif->focal_length_mm.has_value());
    ++count;
  }
  EXPECT_EQ(status.code(), StatusCode::kEndOfStream);
  EXPECT_EQ(count, 11);
}

}  // namespace
}  // namespace viewsphere
