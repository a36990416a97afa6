// Backend registry with capability flags, after OpenCV's videoio: a URI
// "scheme:location" selects the backend; `viewsphere cameras` lists them all.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "capture/frame_source.h"
#include "capture/status.h"

namespace viewsphere {

enum BackendCapability : uint32_t {
  kCapLive = 1u << 0,        // a live camera (frames from now on)
  kCapReplay = 1u << 1,      // recorded frames (folder, video)
  kCapControls = 1u << 2,    // exposure/gain/focus/white balance controls
  kCapEnumerate = 1u << 3,   // can list devices
  kCapMetadata = 1u << 4,    // carries per-frame EXIF/metadata
  kCapPoseControl = 1u << 5, // the caller sets the camera pose (synthetic)
};
std::string CapabilityNames(uint32_t capabilities);  // "live,controls,enumerate"

struct DeviceInfo {
  std::string uri;      // "aravis:Fake_1"
  std::string name;     // human-readable model
  std::string details;  // formats, sizes, serial
  // The transport the device was found on, where a backend has several:
  // Aravis' interface ("GigEVision", "USB3Vision", "Fake"); empty otherwise.
  std::string interface_name;
};

struct Backend {
  std::string scheme;       // "v4l2", "libcamera", "aravis", "folder", "video", "synthetic"
  std::string description;  // one line for `viewsphere cameras`
  uint32_t capabilities = 0;
  bool built = true;        // false: compiled out; create() then fails with kUnavailable
  // Lists devices; may be empty for replay backends.
  std::function<StatusOr<std::vector<DeviceInfo>>()> enumerate;
  // Creates an unopened source for `location` (the part after "scheme:").
  std::function<StatusOr<std::unique_ptr<FrameSource>>(const std::string& location)> create;
};

class SourceRegistry {
 public:
  void Register(Backend backend);
  const std::vector<Backend>& backends() const { return backends_; }
  const Backend* Find(const std::string& scheme) const;
  // Parses "scheme:location" and creates the source; kInvalidArgument names
  // the known schemes when the URI has none of them.
  StatusOr<std::unique_ptr<FrameSource>> Create(const std::string& uri) const;

 private:
  std::vector<Backend> backends_;
};

// A registry holding every backend compiled into capture/.
SourceRegistry MakeBuiltinRegistry();

// Backend factories, one per backend file.
Backend MakeV4l2Backend();
Backend MakeLibcameraBackend();
Backend MakeAravisBackend();
Backend MakeFolderBackend();
Backend MakeVideoBackend();

}  // namespace viewsphere
