#include "capture/image_header.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/folder_source.h"

namespace viewsphere {
namespace {

std::vector<uint8_t> Encode(int width, int height, int type, std::vector<int> params = {}) {
  cv::Mat image(height, width, type);
  cv::randu(image, 0, 255);
  std::vector<uint8_t> bytes;
  EXPECT_TRUE(cv::imencode(".jpg", image, bytes, params));
  return bytes;
}

// A small well-formed grey JPEG by hand: SOI, SOF0 16x8 with one component,
// SOS, scan data with a stuffed byte, a restart marker and fill bytes, EOI.
std::vector<uint8_t> HandMade() {
  return {0xFF, 0xD8,                                                              // SOI
          0xFF, 0xC0, 0x00, 0x0B, 0x08, 0x00, 0x08, 0x00, 0x10, 0x01, 0x01, 0x11, 0x00,  // SOF0 at 2
          0xFF, 0xDA, 0x00, 0x08, 0x01, 0x01, 0x00, 0x00, 0x3F, 0x00,                // SOS at 15
          0x12, 0xFF, 0x00, 0x34, 0xFF, 0xD0, 0x56, 0xFF, 0xFF, 0xD9};              // scan at 25, EOI ends at 35
}

TEST(JpegWalkTest, ReadsAnEncodedColourJpeg) {
  const std::vector<uint8_t> bytes = Encode(64, 48, CV_8UC3);
  const JpegWalk walk = WalkJpeg(bytes, JpegWalkEnd::kEndOfImage);
  ASSERT_TRUE(walk.ok()) << walk.message;
  const JpegHeader& h = walk.header;
  EXPECT_TRUE(h.has_frame_header);
  EXPECT_EQ(h.frame_marker, 0xC0);  // baseline
  EXPECT_EQ(h.precision, 8);
  EXPECT_EQ(h.width, 64);
  EXPECT_EQ(h.height, 48);
  EXPECT_EQ(h.components, 3);
  EXPECT_TRUE(h.has_sos);
  EXPECT_GT(h.scan_offset, 100u);  // after the quantisation and Huffman tables
  EXPECT_LT(h.scan_offset, bytes.size());
  EXPECT_TRUE(h.has_eoi);
  EXPECT_EQ(h.end_offset, bytes.size());  // OpenCV writes nothing after EOI

  // Stopping at the scan reads the same header and leaves EOI unseen.
  const JpegWalk header_only = WalkJpeg(bytes, JpegWalkEnd::kStartOfScan);
  ASSERT_TRUE(header_only.ok()) << header_only.message;
  EXPECT_EQ(header_only.header.width, 64);
  EXPECT_EQ(header_only.header.scan_offset, h.scan_offset);
  EXPECT_FALSE(header_only.header.has_eoi);
}

TEST(JpegWalkTest, ReadsGreyAndProgressiveJpegs) {
  const JpegWalk grey = WalkJpeg(Encode(40, 30, CV_8UC1), JpegWalkEnd::kEndOfImage);
  ASSERT_TRUE(grey.ok()) << grey.message;
  EXPECT_EQ(grey.header.components, 1);
  EXPECT_EQ(grey.header.width, 40);
  EXPECT_EQ(grey.header.height, 30);

  // Progressive: several scans, tables between them.
  const std::vector<uint8_t> bytes = Encode(80, 60, CV_8UC3, {cv::IMWRITE_JPEG_PROGRESSIVE, 1});
  const JpegWalk progressive = WalkJpeg(bytes, JpegWalkEnd::kEndOfImage);
  ASSERT_TRUE(progressive.ok()) << progressive.message;
  EXPECT_EQ(progressive.header.frame_marker, 0xC2);
  EXPECT_EQ(progressive.header.width, 80);
  EXPECT_EQ(progressive.header.height, 60);
  EXPECT_TRUE(progressive.header.has_eoi);
  EXPECT_EQ(progressive.header.end_offset, bytes.size());
}

TEST(JpegWalkTest, HandMadeJpegKnownAnswers) {
  const std::vector<uint8_t> bytes = HandMade();
  const JpegWalk walk = WalkJpeg(bytes, JpegWalkEnd::kEndOfImage);
  ASSERT_TRUE(walk.ok()) << walk.message;
  EXPECT_EQ(walk.header.width, 16);
  EXPECT_EQ(walk.header.height, 8);
  EXPECT_EQ(walk.header.components, 1);
  EXPECT_EQ(walk.header.scan_offset, 25u);
  EXPECT_EQ(walk.header.end_offset, 35u);

  // Camera padding after EOI is not looked at.
  std::vector<uint8_t> padded = bytes;
  padded.insert(padded.end(), {0x00, 0x00, 0xFF, 0x12, 0x00});
  const JpegWalk pad = WalkJpeg(padded, JpegWalkEnd::kEndOfImage);
  ASSERT_TRUE(pad.ok()) << pad.message;
  EXPECT_EQ(pad.header.end_offset, 35u);

  // A zero size is reported, not judged: that is the caller's rule.
  std::vector<uint8_t> zero = bytes;
  zero[7] = zero[8] = 0;  // height 0
  const JpegWalk zero_walk = WalkJpeg(zero, JpegWalkEnd::kEndOfImage);
  ASSERT_TRUE(zero_walk.ok());
  EXPECT_EQ(zero_walk.header.height, 0);
}

TEST(JpegWalkTest, EmptyAndGarbageAreNotJpeg) {
  const JpegWalk empty = WalkJpeg(nullptr, 0, JpegWalkEnd::kEndOfImage);
  EXPECT_EQ(empty.defect, JpegDefect::kNotJpeg);
  EXPECT_EQ(empty.message, "no JPEG start-of-image marker (FFD8) at byte 0");
  EXPECT_EQ(WalkJpeg(std::vector<uint8_t>{}, JpegWalkEnd::kStartOfScan).defect, JpegDefect::kNotJpeg);
  EXPECT_EQ(WalkJpeg(std::vector<uint8_t>{0xFF}, JpegWalkEnd::kEndOfImage).defect, JpegDefect::kNotJpeg);
  EXPECT_EQ(WalkJpeg(std::vector<uint8_t>{0x89, 'P', 'N', 'G'}, JpegWalkEnd::kEndOfImage).defect,
            JpegDefect::kNotJpeg);
}

TEST(JpegWalkTest, EveryDefectKnownAnswer) {
  struct Case {
    std::vector<uint8_t> bytes;
    JpegDefect defect;
    size_t offset;
    const char* message;
  };
  const std::vector<Case> cases = {
      {{0xFF, 0xD8}, JpegDefect::kTruncated, 2,
       "JPEG data ends at byte 2 between segments, before its end-of-image marker"},
      {{0xFF, 0xD8, 0xFF, 0xFF}, JpegDefect::kTruncated, 4,
       "JPEG data ends at byte 4 inside a marker, before its end-of-image marker"},
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00}, JpegDefect::kTruncated, 5,
       "JPEG data ends at byte 5 inside the length of segment FFE0 at byte 2, before its end-of-image marker"},
      // A segment length running past the end.
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x10, 'J', 'F'}, JpegDefect::kTruncated, 8,
       "segment FFE0 at byte 2 claims 16 bytes, only 4 are left"},
      {{0xFF, 0xD8, 0xFF, 0xE1, 0xFF, 0xFF}, JpegDefect::kTruncated, 6,
       "segment FFE1 at byte 2 claims 65535 bytes, only 2 are left"},
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x01, 0x00}, JpegDefect::kBadLength, 2,
       "segment FFE0 at byte 2 has length 1 (< 2)"},
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x00}, JpegDefect::kBadLength, 2,
       "segment FFE0 at byte 2 has length 0 (< 2)"},
      {{0xFF, 0xD8, 0x00, 0xFF, 0xD9}, JpegDefect::kNoMarker, 2, "no JPEG marker at byte 2 (found 00, not FF)"},
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x02, 0x41}, JpegDefect::kNoMarker, 6,
       "no JPEG marker at byte 6 (found 41, not FF)"},
      {{0xFF, 0xD8, 0xFF, 0xDA, 0x00, 0x02, 0xFF, 0xD9}, JpegDefect::kScanBeforeFrame, 2,
       "start-of-scan at byte 2 before any frame header"},
      {{0xFF, 0xD8, 0xFF, 0xFF, 0xFF, 0xD9}, JpegDefect::kNoFrameHeader, 4,
       "end-of-image marker at byte 4 before any frame header"},
      {{0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x07, 0x08, 0x00, 0x08, 0x00, 0x10}, JpegDefect::kBadFrameHeader, 2,
       "frame header (segment FFC0 at byte 2) is 7 bytes, fewer than 8"},
      {{0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x08, 0x08, 0x00, 0x08, 0x00, 0x10, 0x03}, JpegDefect::kBadFrameHeader, 2,
       "frame header (segment FFC0 at byte 2) of 8 bytes declares 3 components"},
      {{0xFF, 0xD8, 0xFF, 0xC2, 0x00, 0x08, 0x08, 0x00, 0x08, 0x00, 0x10, 0x00}, JpegDefect::kBadFrameHeader, 2,
       "frame header (segment FFC2 at byte 2) of 8 bytes declares 0 components"},
  };
  for (const Case& c : cases) {
    const JpegWalk walk = WalkJpeg(c.bytes, JpegWalkEnd::kEndOfImage);
    EXPECT_EQ(walk.defect, c.defect) << c.message;
    EXPECT_EQ(walk.offset, c.offset) << c.message;
    EXPECT_EQ(walk.message, c.message);
    EXPECT_FALSE(walk.ok());
  }

  // A second frame header.
  std::vector<uint8_t> twice = HandMade();
  twice.insert(twice.begin() + 15, twice.begin() + 2, twice.begin() + 15);
  const JpegWalk second = WalkJpeg(twice, JpegWalkEnd::kEndOfImage);
  EXPECT_EQ(second.defect, JpegDefect::kBadFrameHeader);
  EXPECT_EQ(second.message, "second frame header (segment FFC0 at byte 15)");
  EXPECT_TRUE(second.header.has_frame_header);  // the first one was read
}

TEST(JpegWalkTest, TruncatedJpegs) {
  const std::vector<uint8_t> bytes = Encode(64, 48, CV_8UC3);
  const size_t scan = WalkJpeg(bytes, JpegWalkEnd::kStartOfScan).header.scan_offset;
  // Cut in the scan data: the header is complete, the image is not.
  std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<long>((scan + bytes.size()) / 2));
  const JpegWalk walk = WalkJpeg(cut, JpegWalkEnd::kEndOfImage);
  EXPECT_EQ(walk.defect, JpegDefect::kTruncated);
  EXPECT_EQ(walk.offset, cut.size());
  EXPECT_EQ(walk.message, "JPEG data ends at byte " + std::to_string(cut.size()) +
                              " inside scan data, before its end-of-image marker");
  EXPECT_TRUE(walk.header.has_sos);
  EXPECT_EQ(walk.header.width, 64);
  EXPECT_TRUE(WalkJpeg(cut, JpegWalkEnd::kStartOfScan).ok());
  // Only the two EOI bytes missing.
  cut.assign(bytes.begin(), bytes.end() - 2);
  EXPECT_EQ(WalkJpeg(cut, JpegWalkEnd::kEndOfImage).defect, JpegDefect::kTruncated);
  // Every shorter prefix of a good JPEG is truncated, never misread.
  for (size_t n = 2; n < bytes.size(); ++n) {
    const JpegWalk prefix = WalkJpeg(bytes.data(), n, JpegWalkEnd::kEndOfImage);
    ASSERT_EQ(prefix.defect, JpegDefect::kTruncated) << n << ": " << prefix.message;
    ASSERT_EQ(prefix.offset, n);
    const JpegWalk head = WalkJpeg(bytes.data(), n, JpegWalkEnd::kStartOfScan);
    ASSERT_EQ(head.ok(), n >= scan) << n << ": " << head.message;
  }
}

// Hostile input: random bytes behind a SOI and damaged copies of a real
// JPEG. The walk must stay inside the buffer (the vector is sized exactly, so
// a sanitizer build flags any overread) and report offsets inside it.
TEST(JpegWalkTest, GarbageAndMutationsStayInBounds) {
  std::mt19937 random(7);
  const std::vector<uint8_t> good = Encode(32, 24, CV_8UC3);
  for (int round = 0; round < 3000; ++round) {
    std::vector<uint8_t> bytes;
    if (round % 2 == 0) {
      bytes.resize(2 + random() % 300);
      for (uint8_t& b : bytes) b = static_cast<uint8_t>(random() % 4 == 0 ? 0xFF : random());
      bytes[0] = 0xFF;
      bytes[1] = 0xD8;
    } else {
      bytes = good;
      for (int flips = 1 + static_cast<int>(random() % 8); flips > 0; --flips)
        bytes[random() % bytes.size()] = static_cast<uint8_t>(random());
      if (random() % 3 == 0) bytes.resize(random() % bytes.size());
    }
    for (JpegWalkEnd until : {JpegWalkEnd::kStartOfScan, JpegWalkEnd::kEndOfImage}) {
      const JpegWalk walk = WalkJpeg(bytes, until);
      ASSERT_LE(walk.offset, bytes.size());
      if (walk.header.has_sos) {
        ASSERT_LE(walk.header.scan_offset, bytes.size());
      }
      if (walk.header.has_eoi) {
        ASSERT_LE(walk.header.end_offset, bytes.size());
      }
      ASSERT_EQ(walk.ok(), walk.message.empty()) << walk.message;
    }
  }
}

// The folder: replay's probe keeps its own words for each defect.
TEST(JpegWalkTest, FolderProbeMessages) {
  struct Case {
    std::vector<uint8_t> bytes;
    const char* expected;
  };
  const std::vector<uint8_t> good = HandMade();
  std::vector<uint8_t> zero = good;
  zero[9] = zero[10] = 0;  // width 0
  const std::vector<Case> cases = {
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x10, 'J', 'F'},
       "x.jpg is truncated (its JPEG data ends before the end-of-image marker: the copy or recording was cut short); "
       "remove or replace it"},
      {std::vector<uint8_t>(good.begin(), good.end() - 2),
       "x.jpg is truncated (its JPEG data ends before the end-of-image marker: the copy or recording was cut short); "
       "remove or replace it"},
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x02, 0x41},
       "x.jpg has damaged JPEG structure (no marker at byte 6); remove or replace it"},
      {{0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x01, 0x00},
       "x.jpg has damaged JPEG structure (segment length < 2); remove or replace it"},
      {{0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x07, 0x08, 0x00, 0x08, 0x00, 0x10},
       "x.jpg has a damaged JPEG frame header; remove or replace it"},
      {{0xFF, 0xD8, 0xFF, 0xDA, 0x00, 0x02, 0xFF, 0xD9},
       "x.jpg has image data before its JPEG frame header; remove or replace it"},
      {{0xFF, 0xD8, 0xFF, 0xFE, 0x00, 0x02, 0xFF, 0xD9},
       "x.jpg has no JPEG frame header (no image data); remove or replace it"},
      {zero, "x.jpg declares a zero image size; remove or replace it"},
  };
  for (const Case& c : cases) {
    StatusOr<ImageHeader> header = ProbeImageHeader(c.bytes, "x.jpg");
    ASSERT_FALSE(header.ok()) << c.expected;
    EXPECT_EQ(header.status().code(), StatusCode::kCorrupt);
    EXPECT_EQ(header.status().message(), c.expected);
  }
  StatusOr<ImageHeader> header = ProbeImageHeader(good, "x.jpg");
  ASSERT_TRUE(header.ok()) << header.status().ToString();
  EXPECT_EQ(header->format, "jpeg");
  EXPECT_EQ(header->width, 16);
  EXPECT_EQ(header->height, 8);
  EXPECT_EQ(ProbeImageHeader({}, "x.jpg").status().message(), "x.jpg is empty (0 bytes); remove or replace it");
}

// PNM headers whose numbers are too long (found by image_header_fuzz: a
// 100-digit width made the pixel count overflow) are refused, not computed.
TEST(JpegWalkTest, PnmHeadersWithHugeNumbersAreRefused) {
  auto bytes = [](const std::string& text) { return std::vector<uint8_t>(text.begin(), text.end()); };
  const std::string digits(100, '7');
  const std::vector<std::string> texts = {"P4\n" + digits + " 4\n 3P4\n ", "P5\n" + digits + " " + digits + " 255\n",
                                         std::string("P6\n16777217 1 255\n")};
  for (const std::string& text : texts) {
    StatusOr<ImageHeader> header = ProbeImageHeader(bytes(text), "x.pnm");
    ASSERT_FALSE(header.ok()) << text.substr(0, 20);
    EXPECT_EQ(header.status().code(), StatusCode::kCorrupt);
    EXPECT_EQ(header.status().message(),
              "x.pnm declares a PNM image of more than 16777216 pixels on a side; remove or replace it");
  }
  StatusOr<ImageHeader> ok = ProbeImageHeader(bytes("P5\n3 2 255\n" + std::string(6, '\x10')), "x.pgm");
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->width, 3);
  EXPECT_EQ(ok->height, 2);
}

}  // namespace
}  // namespace viewsphere
