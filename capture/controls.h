// Typed camera controls, shared by every backend. A control can be locked for a
// session so that exposure and focus do not drift between shots.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace viewsphere {

enum class ControlId {
  kExposureUs,        // exposure time, microseconds (double)
  kAutoExposure,      // bool
  kGainDb,            // analog gain, dB (double)
  kFocus,             // lens position, backend units (double)
  kAutoFocus,         // bool
  kWhiteBalanceK,     // colour temperature, kelvin (double)
  kAutoWhiteBalance,  // bool
  kFrameRate,         // frames per second (double)
  kPixelFormat,       // PixelFormat name (string), read-only while streaming
  kWidth,             // pixels (int), read-only while streaming
  kHeight,            // pixels (int), read-only while streaming
};

const char* ControlName(ControlId id);  // "exposure_us"
std::optional<ControlId> ParseControlName(const std::string& name);

using ControlValue = std::variant<bool, int64_t, double, std::string>;
std::string ControlValueToString(const ControlValue& value);

struct ControlInfo {
  ControlId id;
  ControlValue min;
  ControlValue max;
  ControlValue default_value;
  bool read_only = false;
};

}  // namespace viewsphere
