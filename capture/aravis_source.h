// Aravis backend: GenICam GigE Vision and USB3 Vision cameras through Aravis 0.8.
//
// URI: aravis:<device-id>[?key=value[&key=value]] (query rules: capture/uri.h)
//   <device-id>  the camera as Aravis names it (`viewsphere cameras` lists them):
//                "Basler-21345678", an IP address "192.168.1.20", "Aravis-Fake-GV01"
//                (arv-fake-gv-camera-0.8) or "Fake_1" (Aravis' in-process fake camera,
//                no network needed). Empty: the first camera Aravis finds.
//   packet_size  GigE Vision stream packet size in bytes (GevSCPSPacketSize), e.g.
//                aravis:127.0.0.1?packet_size=8000. Large packets cut the per-packet
//                cost; the NIC's MTU must carry them. Configure() clamps it to the
//                camera's bounds (kAdjusted); on a non-GigE camera it is ignored
//                (kAdjusted with a message). Default: Aravis' own negotiation.
//   probe_ms     after this long without a frame while streaming, the device is
//                probed; a probe that fails means the camera is lost (kDeviceLost).
//   interface    the one Aravis interface to look on: Fake, GigEVision or
//                USB3Vision (case-sensitive; anything else is kInvalidArgument
//                listing these). Without it Aravis searches every enabled
//                interface, and a device id can match a camera on another one;
//                with it the camera is discovered and opened through that
//                interface only, and kNotFound ("'<id>' not found on interface
//                USB3Vision ...") says what the interface lists and on which
//                other interface the id is, if any. No device id: the first
//                camera on the interface. `viewsphere cameras` says each
//                camera's interface.
//   address      GigE Vision only (implies interface=GigEVision): an IPv4 address
//                is opened directly (aravis:?address=192.168.1.20; with a device
//                id, the camera there must be that one), a subnet limits
//                discovery to it (aravis:Basler-21345678?address=192.168.1.0/24;
//                no id: the first camera there).
//
// Threads: Aravis' stream thread fills ArvBuffers; a worker thread of this source
// converts each completed buffer with one copy (RGB8 -> BGR, Bayer demosaic with
// cv::cvtColor, Mono8/Mono16 copied as one channel) into a bounded BufferPool and
// pushes the Frame into a FrameQueue that Next() pops on the caller's thread.
// The worker keeps the stream thread free so GigE packets are not lost while a
// frame is converted. A lost camera (ArvDevice "control-lost", or a failed probe)
// fails the queue with kDeviceLost instead of crashing; Stop() and Close() then
// return at once and leave Aravis' slow release of the dead device (seconds of
// GVCP retries) to a background thread that is joined at exit.
//
// Mono16 is delivered as CV_16UC1 (lossless); every other format as CV_8UC1
// (Mono8) or CV_8UC3 BGR. Gain is what Aravis reads: SFNC Gain in dB where the
// camera has it, else the vendor's raw gain (GainRaw, as on the fakes).
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "capture/frame_queue.h"
#include "capture/frame_source.h"

// Aravis' GObject types, declared here so that users of this header do not
// need the GLib include paths (same typedefs as in <arv.h>).
typedef struct _ArvCamera ArvCamera;
typedef struct _ArvStream ArvStream;
typedef struct _ArvBuffer ArvBuffer;

namespace viewsphere {

struct AravisOptions {
  // Aravis device id, IP address, or "Fake_<n>"; empty = first camera found.
  std::string device_id;
  // GigE Vision packet size in bytes; 0 = let Aravis negotiate it.
  int packet_size = 0;
  // Stall time (ms) after which the device is probed for being lost; the
  // effective value is at least three frame periods.
  int probe_ms = 2000;
  // The one Aravis interface to look for the camera on (AravisInterfaceNames():
  // "Fake", "GigEVision", "USB3Vision"); empty = every enabled interface.
  std::string interface_name;
  // GigE Vision only: an IPv4 address, opened directly ("192.168.1.20"), or a
  // subnet that discovery is limited to ("192.168.1.0/24"); empty = anywhere.
  std::string address;

  Status Check() const;
  // Parses the part of the URI after "aravis:", e.g. "Fake_1?packet_size=8000".
  static StatusOr<AravisOptions> FromLocation(const std::string& location);
  // The URI these options stand for, e.g. "aravis:127.0.0.1?packet_size=8000".
  std::string ToUri() const;
};

// The values interface= takes, sorted: Aravis' interface ids.
const std::vector<std::string>& AravisInterfaceNames();

class AravisSource final : public FrameSource {
 public:
  explicit AravisSource(AravisOptions options);
  ~AravisSource() override;

  SourceInfo Info() const override;
  SourceStats Stats() const override;
  std::vector<ControlInfo> ListControls() const override;
  StatusOr<ControlValue> GetControl(ControlId id) const override;

  // TEST ONLY: the open Aravis camera (nullptr when closed), e.g. to reach
  // Aravis' fake camera and inject pixels. Do not call Aravis on it while the
  // source streams, except for the fake camera's fill pattern.
  ArvCamera* camera_for_testing() const { return camera_; }

 protected:
  Status DoOpen() override;
  ConfigStatus DoConfigure(StreamConfig* config, std::string* message) override;
  Status DoStart() override;
  Status DoNext(Frame* frame, std::chrono::milliseconds timeout) override;
  Status DoStop() override;
  void DoClose() override;
  Status DoSetControl(ControlId id, const ControlValue& value) override;

 private:
  // Worker thread: pops completed ArvBuffers, converts and queues them.
  void StreamLoop(int probe_after_ms);
  // Converts one completed buffer into a pooled Frame and queues it.
  void Deliver(ArvBuffer* buffer);
  // Opens the camera on options_.interface_name / options_.address only; the
  // caller holds Aravis' system mutex.
  StatusOr<ArvCamera*> OpenPinned() const;
  // True when the device no longer answers (probe under camera_mutex_).
  bool ProbeLost();
  Status LostStatus(const std::string& why) const;
  // Stops the worker and the stream; skips device writes when `lost`.
  void StopStreaming();
  // Display name for messages: "'Aravis-Fake-GV01' (aravis:127.0.0.1)".
  std::string DeviceName() const;

  const AravisOptions options_;
  SourceInfo info_;

  // Serialises every call on camera_ (GenICam node access is not thread-safe).
  mutable std::mutex camera_mutex_;
  ArvCamera* camera_ = nullptr;
  ArvStream* stream_ = nullptr;
  unsigned long control_lost_handler_ = 0;
  // Set by Aravis' heartbeat thread on "control-lost"; shared with the signal
  // closure so that it outlives this object if Aravis emits late.
  std::shared_ptr<std::atomic<bool>> control_lost_;
  std::atomic<bool> lost_{false};
  bool is_gv_ = false;

  std::shared_ptr<BufferPool> pool_;
  std::unique_ptr<FrameQueue> queue_;
  std::thread worker_;
  std::atomic<bool> stop_worker_{false};
  size_t payload_size_ = 0;  // bytes allocated per ArvBuffer
  uint64_t sequence_ = 0;    // worker thread only

  std::atomic<uint64_t> delivered_{0};
  std::atomic<uint64_t> dropped_{0};
  std::atomic<uint64_t> errors_{0};
};

}  // namespace viewsphere
