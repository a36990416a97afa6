#include "capture/controls.h"

#include <array>
#include <sstream>
#include <utility>

#include "capture/frame.h"

namespace viewsphere {

namespace {
constexpr std::array<std::pair<ControlId, const char*>, 11> kControlNames = {{
    {ControlId::kExposureUs, "exposure_us"},
    {ControlId::kAutoExposure, "auto_exposure"},
    {ControlId::kGainDb, "gain_db"},
    {ControlId::kFocus, "focus"},
    {ControlId::kAutoFocus, "auto_focus"},
    {ControlId::kWhiteBalanceK, "white_balance_k"},
    {ControlId::kAutoWhiteBalance, "auto_white_balance"},
    {ControlId::kFrameRate, "frame_rate"},
    {ControlId::kPixelFormat, "pixel_format"},
    {ControlId::kWidth, "width"},
    {ControlId::kHeight, "height"},
}};

constexpr std::array<std::pair<PixelFormat, const char*>, 11> kFormatNames = {{
    {PixelFormat::kAny, "any"},
    {PixelFormat::kGray8, "Mono8"},
    {PixelFormat::kGray16, "Mono16"},
    {PixelFormat::kRGB8, "RGB8"},
    {PixelFormat::kBGR8, "BGR8"},
    {PixelFormat::kYUYV, "YUYV"},
    {PixelFormat::kMJPEG, "MJPEG"},
    {PixelFormat::kBayerRG8, "BayerRG8"},
    {PixelFormat::kBayerGR8, "BayerGR8"},
    {PixelFormat::kBayerGB8, "BayerGB8"},
    {PixelFormat::kBayerBG8, "BayerBG8"},
}};
}  // namespace

const char* ControlName(ControlId id) {
  for (const auto& [cid, name] : kControlNames)
    if (cid == id) return name;
  return "unknown";
}

std::optional<ControlId> ParseControlName(const std::string& name) {
  for (const auto& [cid, cname] : kControlNames)
    if (name == cname) return cid;
  return std::nullopt;
}

std::string ControlValueToString(const ControlValue& value) {
  std::ostringstream out;
  std::visit(
      [&out](const auto& v) {
        if constexpr (std::is_same_v<std::decay_t<decltype(v)>, bool>) out << (v ? "true" : "false");
        else out << v;
      },
      value);
  return out.str();
}

const char* PixelFormatName(PixelFormat format) {
  for (const auto& [f, name] : kFormatNames)
    if (f == format) return name;
  return "unknown";
}

std::optional<PixelFormat> ParsePixelFormat(const std::string& name) {
  for (const auto& [f, fname] : kFormatNames)
    if (name == fname) return f;
  if (name == "GRAY8") return PixelFormat::kGray8;
  if (name == "MJPG") return PixelFormat::kMJPEG;
  return std::nullopt;
}

}  // namespace viewsphere
