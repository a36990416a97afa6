// A frame as handed to the application thread, and the pixel formats the
// backends negotiate.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "capture/exif.h"

namespace viewsphere {

enum class PixelFormat {
  kAny = 0,  // let the backend choose (configuration only)
  kGray8,
  kGray16,
  kRGB8,
  kBGR8,
  kYUYV,
  kMJPEG,
  kBayerRG8,
  kBayerGR8,
  kBayerGB8,
  kBayerBG8,
};

const char* PixelFormatName(PixelFormat format);          // "BayerRG8"
std::optional<PixelFormat> ParsePixelFormat(const std::string& name);

struct Frame {
  // Pixels delivered to the app: CV_8UC3 BGR, or CV_8UC1 / CV_16UC1 for mono
  // sources (Mono16 keeps its bit depth).
  // May view a pooled buffer: `lease` keeps it alive and returns it to the
  // pool when the last copy of the Frame goes away.
  cv::Mat image;
  std::shared_ptr<void> lease;
  uint64_t sequence = 0;              // backend frame counter, from 0 at Start()
  int64_t timestamp_ns = 0;           // capture time (device clock where known)
  PixelFormat source_format = PixelFormat::kAny;  // format on the wire
  int copies = 0;                     // full-frame memcpy's between driver and app
  std::string source_name;            // file name for replay sources, else empty
  std::optional<ExifInfo> exif;       // EXIF carried by a replayed file
  std::map<std::string, std::string> metadata;  // backend-specific extras
};

}  // namespace viewsphere
