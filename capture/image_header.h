// What the marker segments of a JPEG say, read without decoding it: the one
// JPEG marker walker of capture/, used by the folder: replay's header probe
// (ProbeImageHeader) and by the V4L2 backend's MJPEG frame check.
//
// The walk starts at SOI (FF D8) and reads marker segments (FF, fill bytes FF,
// the marker, a big-endian length that counts itself) up to the first SOS,
// then, when asked for the whole image, skips each scan's entropy-coded data
// (FF 00 stuffing, RST0..7, fill bytes) to the next marker, until EOI (FF D9).
// Bytes after EOI are not looked at (cameras pad their buffers). Every read is
// bounds-checked against `size`, so hostile data cannot make it read outside
// the buffer; the walk is linear in `size`.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace viewsphere {

// What the walk read, up to where it stopped.
struct JpegHeader {
  bool has_frame_header = false;  // a start-of-frame segment (SOF0..15 but DHT, JPG, DAC) was read
  uint8_t frame_marker = 0;       // its marker: 0xC0 baseline, 0xC1 extended, 0xC2 progressive, ...
  int precision = 0;              // sample bits (8, 12, ...)
  int width = 0;                  // samples per line; may be 0 (damaged file)
  int height = 0;                 // lines; may be 0 (damaged file, or a DNL-defined height)
  int components = 0;             // 1 grey, 3 YCbCr/RGB, 4 CMYK
  bool has_sos = false;           // a start-of-scan segment was reached
  size_t scan_offset = 0;         // first byte of the first scan's entropy-coded data
  bool has_eoi = false;           // the end-of-image marker was reached
  size_t end_offset = 0;          // one past the EOI marker: the image is bytes [0, end_offset)
};

enum class JpegWalkEnd {
  kStartOfScan,  // stop after the first SOS segment (or at an EOI before it)
  kEndOfImage,   // go on through the scans to EOI
};

enum class JpegDefect {
  kNone,
  kNotJpeg,          // no SOI marker (FF D8) at byte 0
  kTruncated,        // the data ends before the walk does: inside a segment, inside scan data, or
                     // before the SOS (kStartOfScan) / EOI (kEndOfImage) marker
  kNoMarker,         // a byte other than FF where a marker must begin
  kBadLength,        // a segment length below 2
  kBadFrameHeader,   // a frame header too short for its fields or its components, with no
                     // components, or a second frame header
  kScanBeforeFrame,  // a start-of-scan before any frame header
  kNoFrameHeader,    // end-of-image before any frame header
};

struct JpegWalk {
  JpegHeader header;       // what was read before the walk stopped (also on a defect)
  JpegDefect defect = JpegDefect::kNone;
  size_t offset = 0;       // byte at which the defect was found (the data's size when it ran out)
  std::string message;     // the defect in words: "segment FFE1 at byte 2 claims 4000 bytes, only 98 are left"
  bool ok() const { return defect == JpegDefect::kNone; }
};

// Walks `size` bytes at `data` (nullptr allowed when size is 0). A walk that
// stops at EOI is ok() even without a SOS (a tables-only image): callers
// that need pixels check header.has_sos.
JpegWalk WalkJpeg(const uint8_t* data, size_t size, JpegWalkEnd until);
inline JpegWalk WalkJpeg(const std::vector<uint8_t>& bytes, JpegWalkEnd until) {
  return WalkJpeg(bytes.data(), bytes.size(), until);
}

}  // namespace viewsphere
