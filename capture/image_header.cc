#include "capture/image_header.h"

#include <cstdio>
#include <cstring>

namespace viewsphere {

namespace {

std::string MarkerName(uint8_t marker) {
  char text[8];
  std::snprintf(text, sizeof(text), "FF%02X", marker);
  return text;
}

bool IsFrameHeader(uint8_t marker) {
  return marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
}

// Markers that stand alone, without a length: TEM and RST0..7.
bool HasNoLength(uint8_t marker) { return marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7); }

size_t Be16(const uint8_t* data, size_t pos) { return (size_t{data[pos]} << 8) | data[pos + 1]; }

}  // namespace

JpegWalk WalkJpeg(const uint8_t* data, size_t size, JpegWalkEnd until) {
  JpegWalk walk;
  JpegHeader& h = walk.header;
  auto fail = [&walk](JpegDefect defect, size_t offset, std::string message) {
    walk.defect = defect;
    walk.offset = offset;
    walk.message = std::move(message);
    return walk;
  };
  const std::string goal = until == JpegWalkEnd::kStartOfScan ? "start-of-scan" : "end-of-image";
  auto ends = [&](const std::string& where) {
    return fail(JpegDefect::kTruncated, size,
                "JPEG data ends at byte " + std::to_string(size) + " " + where + ", before its " + goal + " marker");
  };
  if (size < 2 || data[0] != 0xFF || data[1] != 0xD8)
    return fail(JpegDefect::kNotJpeg, 0, "no JPEG start-of-image marker (FFD8) at byte 0");
  size_t pos = 2;
  while (true) {
    if (pos >= size) return ends("between segments");
    if (data[pos] != 0xFF) {
      char found[8];
      std::snprintf(found, sizeof(found), "%02X", data[pos]);
      return fail(JpegDefect::kNoMarker, pos,
                  "no JPEG marker at byte " + std::to_string(pos) + " (found " + found + ", not FF)");
    }
    while (pos < size && data[pos] == 0xFF) ++pos;  // fill bytes
    if (pos >= size) return ends("inside a marker");
    const size_t marker_at = pos - 1;
    const uint8_t marker = data[pos++];
    const std::string segment = "segment " + MarkerName(marker) + " at byte " + std::to_string(marker_at);
    if (marker == 0xD9) {  // EOI
      if (!h.has_frame_header)
        return fail(JpegDefect::kNoFrameHeader, marker_at,
                    "end-of-image marker at byte " + std::to_string(marker_at) + " before any frame header");
      h.has_eoi = true;
      h.end_offset = pos;
      return walk;
    }
    if (HasNoLength(marker)) continue;
    if (size - pos < 2) return ends("inside the length of " + segment);
    const size_t length = Be16(data, pos);
    if (length < 2)
      return fail(JpegDefect::kBadLength, marker_at, segment + " has length " + std::to_string(length) + " (< 2)");
    if (length > size - pos)
      return fail(JpegDefect::kTruncated, size,
                  segment + " claims " + std::to_string(length) + " bytes, only " + std::to_string(size - pos) +
                      " are left");
    // From here on [pos, pos + length) lies inside the data.
    if (IsFrameHeader(marker)) {
      if (h.has_frame_header)
        return fail(JpegDefect::kBadFrameHeader, marker_at,
                    "second frame header (" + segment + ")");
      if (length < 8)
        return fail(JpegDefect::kBadFrameHeader, marker_at,
                    "frame header (" + segment + ") is " + std::to_string(length) + " bytes, fewer than 8");
      h.precision = data[pos + 2];
      h.height = static_cast<int>(Be16(data, pos + 3));
      h.width = static_cast<int>(Be16(data, pos + 5));
      h.components = data[pos + 7];
      if (h.components == 0 || length < 8 + 3 * static_cast<size_t>(h.components))
        return fail(JpegDefect::kBadFrameHeader, marker_at,
                    "frame header (" + segment + ") of " + std::to_string(length) + " bytes declares " +
                        std::to_string(h.components) + " components");
      h.has_frame_header = true;
      h.frame_marker = marker;
    }
    pos += length;
    if (marker != 0xDA) continue;
    // Start of scan.
    if (!h.has_frame_header)
      return fail(JpegDefect::kScanBeforeFrame, marker_at,
                  "start-of-scan at byte " + std::to_string(marker_at) + " before any frame header");
    if (!h.has_sos) {
      h.has_sos = true;
      h.scan_offset = pos;
    }
    if (until == JpegWalkEnd::kStartOfScan) return walk;
    // Entropy-coded data up to the next real marker.
    while (true) {
      if (pos >= size) return ends("inside scan data");
      const void* found = std::memchr(data + pos, 0xFF, size - pos);
      if (!found) return ends("inside scan data");
      const size_t at = static_cast<size_t>(static_cast<const uint8_t*>(found) - data);
      if (at + 1 >= size) return ends("inside scan data");
      const uint8_t next = data[at + 1];
      if (next == 0x00 || (next >= 0xD0 && next <= 0xD7)) {
        pos = at + 2;  // stuffed byte or restart marker
      } else if (next == 0xFF) {
        pos = at + 1;  // fill byte before a marker
      } else {
        pos = at;
        break;
      }
    }
  }
}

}  // namespace viewsphere
