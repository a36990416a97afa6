// libcamera:<id> — cameras through libcamera 0.0.3 (Raspberry Pi CSI cameras,
// UVC, IPU3, RkISP1, ...), following simple-cam: CameraManager (one per
// process) -> acquire -> generateConfiguration -> validate -> configure ->
// FrameBufferAllocator -> requests -> requestCompleted (libcamera's thread:
// mmap'ed planes are converted into a pooled buffer, pushed to the queue and
// the request is queued again) -> stop -> release.
//
// <id> is a libcamera camera id (as `viewsphere cameras` lists it) or an index
// into that list. URI query: role=viewfinder (default) | still | video,
// e.g. `libcamera:0?role=still`.
//
// The pure mapping between viewsphere's types and libcamera's (pixel formats,
// stream configuration, validate() outcome, controls, frame conversion) is
// exposed below so that it is unit-tested without a camera.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <libcamera/camera.h>
#include <libcamera/controls.h>
#include <libcamera/framebuffer_allocator.h>
#include <libcamera/pixel_format.h>
#include <libcamera/request.h>
#include <libcamera/stream.h>

#include "capture/frame_queue.h"
#include "capture/frame_source.h"
#include "capture/source_registry.h"

namespace viewsphere {

// Our pixel format as a libcamera (DRM fourcc) format. Note the DRM naming:
// libcamera's RGB888 stores B,G,R bytes (our BGR8) and BGR888 stores R,G,B
// (our RGB8). nullopt where libcamera has no equivalent (Mono16, kAny).
std::optional<libcamera::PixelFormat> ToLibcameraPixelFormat(PixelFormat format);
// The inverse; nullopt for formats viewsphere cannot convert (NV12, packed RAW10, ...).
std::optional<PixelFormat> FromLibcameraPixelFormat(const libcamera::PixelFormat& format);

// Writes the requested size, pixel format and buffer count into `stream`.
// Zero sizes and kAny keep the camera's proposal; kAny with an unconvertible
// proposal picks the first convertible format the stream offers (BGR8, RGB8,
// YUYV, MJPEG, Mono8, Bayer). kUnsupported when the requested format has no
// libcamera equivalent.
Status ApplyStreamConfig(const StreamConfig& config, libcamera::StreamConfiguration* stream);
// Reads size, pixel format and buffer count back (after validate()).
void ReadStreamConfig(const libcamera::StreamConfiguration& stream, StreamConfig* config);
// Maps CameraConfiguration::validate()'s outcome; for kAdjusted / kInvalid
// `message` says what changed or why, comparing `requested` with `result`.
ConfigStatus MapValidateStatus(libcamera::CameraConfiguration::Status status, const StreamConfig& requested,
                               const StreamConfig& result, std::string* message);

// The libcamera control behind one of ours (nullptr: none): kExposureUs ->
// ExposureTime, kAutoExposure -> AeEnable, kGainDb -> AnalogueGain (linear),
// kFocus -> LensPosition (dioptres), kAutoFocus -> AfMode, kWhiteBalanceK ->
// ColourTemperature, kAutoWhiteBalance -> AwbEnable, kFrameRate -> FrameDurationLimits.
const libcamera::ControlId* LibcameraControlFor(ControlId id);
// Sets `value` (our units) into `list` in libcamera's units; kInvalidArgument
// for a wrong value type or range, kUnsupported for a control libcamera lacks.
Status ToLibcameraControl(ControlId id, const ControlValue& value, libcamera::ControlList* list);
// Reads our control from request metadata or a control list; nullopt when absent.
std::optional<ControlValue> FromLibcameraControls(ControlId id, const libcamera::ControlList& list);
// A libcamera ControlInfo (min/max/default) in our units.
std::optional<ControlInfo> FromLibcameraControlInfo(ControlId id, const libcamera::ControlInfo& info);

// Converts one mapped plane of `format` (bytes, row stride) into `out`, which
// has the delivered geometry: CV_8UC1 for Mono8, else CV_8UC3 BGR.
Status ConvertLibcameraFrame(PixelFormat format, const uint8_t* data, size_t bytes, int width, int height,
                             int stride, cv::Mat* out);

// kNotFound for a camera id that libcamera does not know, listing the
// `available` ids and what to check.
Status LibcameraCameraNotFound(const std::string& id, const std::vector<std::string>& available);

// Cameras libcamera sees (an empty list when there are none).
StatusOr<std::vector<DeviceInfo>> EnumerateLibcameraCameras();

class LibcameraSource final : public FrameSource {
 public:
  LibcameraSource(std::string id, libcamera::StreamRole role);
  ~LibcameraSource() override;

  SourceInfo Info() const override;
  SourceStats Stats() const override;
  std::vector<ControlInfo> ListControls() const override;
  StatusOr<ControlValue> GetControl(ControlId id) const override;

 protected:
  Status DoOpen() override;
  ConfigStatus DoConfigure(StreamConfig* config, std::string* message) override;
  Status DoStart() override;
  Status DoNext(Frame* frame, std::chrono::milliseconds timeout) override;
  Status DoStop() override;
  void DoClose() override;
  Status DoSetControl(ControlId id, const ControlValue& value) override;

 private:
  struct MappedPlane {
    void* address = nullptr;  // mmap'ed region (whole dmabuf from 0)
    size_t mapped_length = 0;
    const uint8_t* data = nullptr;  // first byte of the plane
    size_t length = 0;
  };
  void OnRequestCompleted(libcamera::Request* request);
  void OnDisconnected();
  void ReleaseBuffers();

  const std::string id_;
  const libcamera::StreamRole role_;
  std::shared_ptr<libcamera::Camera> camera_;
  std::unique_ptr<libcamera::CameraConfiguration> camera_config_;
  libcamera::Stream* stream_ = nullptr;
  PixelFormat format_ = PixelFormat::kAny;
  int width_ = 0, height_ = 0, stride_ = 0;
  std::string model_;

  std::unique_ptr<libcamera::FrameBufferAllocator> allocator_;
  std::vector<std::unique_ptr<libcamera::Request>> requests_;
  std::map<const libcamera::FrameBuffer*, MappedPlane> planes_;
  std::shared_ptr<BufferPool> pool_;
  std::unique_ptr<FrameQueue> queue_;
  std::atomic<bool> streaming_{false};
  std::optional<unsigned int> first_sequence_;

  mutable std::mutex controls_mutex_;
  libcamera::ControlList pending_controls_;         // applied with the next request
  libcamera::ControlList last_metadata_;            // of the last completed request
  std::map<ControlId, ControlValue> set_controls_;  // what the app asked for

  std::atomic<uint64_t> delivered_{0};
  std::atomic<uint64_t> dropped_{0};
  std::atomic<uint64_t> errors_{0};
};

}  // namespace viewsphere
