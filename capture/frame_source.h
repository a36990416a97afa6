// FrameSource: one interface for every camera and replay backend, with the
// explicit lifecycle of libcamera's simple-cam:
//   Open -> Configure (validate; may adjust) -> Start -> Next()... -> Stop -> Close
// Backends deliver completions from their own threads into a bounded queue;
// Next() hands them to the caller's thread. Calls out of order fail with
// kFailedPrecondition; a device error moves the source to kError, never a crash.
#pragma once

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "capture/controls.h"
#include "capture/frame.h"
#include "capture/status.h"

namespace viewsphere {

struct StreamConfig {
  int width = 0;                               // 0 = backend default
  int height = 0;                              // 0 = backend default
  PixelFormat pixel_format = PixelFormat::kAny;  // wire format; kAny = backend choice
  double frame_rate = 0.0;                     // 0 = backend default / as fast as possible
  int buffer_count = 4;                        // size of the bounded buffer pool
  // Region of interest offset (GenICam OffsetX/OffsetY); 0 = none.
  int offset_x = 0;
  int offset_y = 0;

  Status Check() const;
};

// Outcome of Configure(), as in libcamera's CameraConfiguration::validate().
enum class ConfigStatus { kValid, kAdjusted, kInvalid };

enum class SourceState { kClosed, kOpen, kConfigured, kStreaming, kError };
const char* SourceStateName(SourceState state);

struct SourceInfo {
  std::string uri;      // as given by the user, e.g. "aravis:Fake_1"
  std::string backend;  // scheme, e.g. "aravis"
  std::string model;    // camera model / file name
  std::string serial;   // serial number where known
  // Pixel pitch in micrometres where the device reports it (GenICam
  // SensorPixelWidth), for intrinsics without a calibration.
  double pixel_pitch_um = 0.0;
};

struct SourceStats {
  uint64_t delivered = 0;  // frames handed to the app
  uint64_t dropped = 0;    // frames dropped because the pool was exhausted
  uint64_t errors = 0;     // incomplete/failed buffers
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;

  Status Open();
  // Validates `config` against the device, adjusting it in place where the
  // device cannot do exactly what was asked. On kInvalid, `message` says why.
  ConfigStatus Configure(StreamConfig* config, std::string* message = nullptr);
  Status Start();
  // Waits up to `timeout` for the next completed frame on the caller's thread.
  // kTimeout when none came; kDeviceLost when the device went away;
  // kEndOfStream when a replay is exhausted.
  Status Next(Frame* frame, std::chrono::milliseconds timeout);
  Status Stop();
  void Close();

  SourceState state() const;
  const StreamConfig& config() const { return config_; }
  virtual SourceInfo Info() const = 0;
  virtual SourceStats Stats() const { return {}; }

  // Controls. SetControl on a locked control fails with kBusy.
  virtual std::vector<ControlInfo> ListControls() const { return {}; }
  Status SetControl(ControlId id, const ControlValue& value);
  virtual StatusOr<ControlValue> GetControl(ControlId id) const;
  // Freezes the listed controls at their current values: auto modes are
  // switched off first, then the values are read back and kept.
  Status LockControls(const std::vector<ControlId>& ids);
  const std::map<ControlId, ControlValue>& locked_controls() const { return locked_; }

 protected:
  FrameSource() = default;
  virtual Status DoOpen() = 0;
  virtual ConfigStatus DoConfigure(StreamConfig* config, std::string* message) = 0;
  virtual Status DoStart() = 0;
  virtual Status DoNext(Frame* frame, std::chrono::milliseconds timeout) = 0;
  virtual Status DoStop() = 0;
  virtual void DoClose() = 0;
  virtual Status DoSetControl(ControlId id, const ControlValue& value);
  // Backends call this when the device fails (unplug, lost camera).
  void SetError(const Status& status);

 private:
  mutable std::mutex state_mutex_;
  SourceState state_ = SourceState::kClosed;
  Status error_;
  StreamConfig config_;
  std::map<ControlId, ControlValue> locked_;
};

}  // namespace viewsphere
