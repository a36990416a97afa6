// V4L2 frame source on libv4l2: URI "v4l2:/dev/videoN" (or "v4l2:N").
//
// Every device call goes through a V4l2Syscalls table (libv4l2 by default), so
// tests can serve a simulated device. Streaming uses memory-mapped buffers; a
// capture thread polls the device, dequeues each buffer, converts it once into
// a pooled BGR (or mono) buffer and requeues it at once, so the driver never
// waits for the application.
//
// Format choice for PixelFormat::kAny (see V4l2FormatPreference):
//   * native formats before the ones libv4l2 only emulates by converting;
//   * frames larger than 640x480: MJPEG, YUYV, RGB24, BGR24, GREY, because
//     uncompressed 720p and up exceeds USB 2 bandwidth at full rate, so
//     webcams offer it only at a few frames per second;
//   * up to 640x480: RGB24, BGR24, YUYV, MJPEG, GREY (no compression
//     artefacts to disturb feature matching);
//   * but a format that offers the requested size (then the requested rate)
//     beats a preferred one that does not.
// Row stride: uncompressed frames are read row by row at the bytesperline the
// driver answers to VIDIOC_S_FMT (rows may be padded, e.g. aligned to 32 or 64
// bytes; the padding is skipped). Configure() refuses a driver whose
// bytesperline is less than width x bytes per pixel, or whose sizeimage is less
// than bytesperline x height (kInvalid, kUnsupported's message naming the
// device and the numbers); 0 in either field counts as unset (packed rows).
//
// Sizes: the nearest offered size by |dw| + |dh| (stepwise ranges: clamped and
// snapped to the step). Rates: the nearest offered interval, set with
// VIDIOC_S_PARM. Whatever differs from the request makes Configure() return
// kAdjusted with a message saying what was changed.
//
// Controls: exposure_us <-> V4L2_CID_EXPOSURE_ABSOLUTE (100 us units),
// auto_exposure <-> V4L2_CID_EXPOSURE_AUTO (on: aperture priority, or full
// auto where the menu lacks it; off: manual), gain_db <-> V4L2_CID_GAIN (V4L2
// defines no unit for gain: the value is the driver's, passed through),
// focus <-> V4L2_CID_FOCUS_ABSOLUTE, auto_focus <-> V4L2_CID_FOCUS_AUTO,
// white_balance_k <-> V4L2_CID_WHITE_BALANCE_TEMPERATURE, auto_white_balance
// <-> V4L2_CID_AUTO_WHITE_BALANCE, frame_rate <-> VIDIOC_G/S_PARM; width,
// height and pixel_format are read-only (set them through Configure()).
#pragma once

#include <linux/videodev2.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "capture/frame_queue.h"
#include "capture/frame_source.h"
#include "capture/source_registry.h"
#include "capture/v4l2_syscalls.h"

namespace viewsphere {

class V4l2Source : public FrameSource {
 public:
  struct Options {
    std::string device_path;                 // device node, e.g. "/dev/video0"
    std::shared_ptr<V4l2Syscalls> syscalls;  // device calls; null: libv4l2
    // Period of the capture thread's poll; bounds how long Stop() waits.
    int poll_timeout_ms = 50;
    // Failed dequeues in a row (other than unplug, which is immediate) after
    // which the device counts as lost.
    int max_consecutive_failures = 30;

    Status Check() const;
  };

  explicit V4l2Source(Options options);
  ~V4l2Source() override;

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
  struct MappedBuffer {
    void* data = nullptr;
    size_t length = 0;
  };
  // The format the driver accepted in Configure().
  struct WireFormat {
    uint32_t fourcc = 0;
    PixelFormat format = PixelFormat::kAny;
    int width = 0;
    int height = 0;
    uint32_t bytesperline = 0;
    uint32_t sizeimage = 0;
  };
  // A V4L2 control found on the device, and the viewsphere control it backs.
  struct DeviceControl {
    ControlId id;
    v4l2_queryctrl info;
  };

  std::string DeviceName() const;  // "/dev/video0 (HD Webcam)"
  // The wire format from what S_FMT answered; kUnsupported, naming the device
  // and the numbers, when bytesperline is less than a row (width x bytes per
  // pixel) or sizeimage less than bytesperline x height.
  StatusOr<WireFormat> CheckWireFormat(const v4l2_pix_format& pix, PixelFormat format) const;
  Status ErrnoStatus(const char* call, int error) const;
  void QueryControls();
  const DeviceControl* FindControl(ControlId id) const;
  StatusOr<double> CurrentFrameRate() const;
  Status SetFrameRate(double fps);
  // Joins the capture thread, stops the stream, unmaps and frees the buffers.
  // Safe to call in any state; STREAMOFF may fail after an unplug.
  Status StopStreaming();
  void CaptureLoop();
  // Converts and queues one dequeued buffer; the caller requeues it.
  void DeliverBuffer(const v4l2_buffer& buffer);
  // MJPEG/YUYV/RGB24/BGR24/GREY -> `out` (pre-sized pooled buffer).
  Status ConvertBuffer(const uint8_t* data, size_t bytesused, cv::Mat* out) const;
  void FailStream(const std::string& call, int error);

  const Options options_;
  const std::shared_ptr<V4l2Syscalls> syscalls_;
  int fd_ = -1;                          // device handle; -1 while closed
  std::string card_;                     // VIDIOC_QUERYCAP card name, once open
  std::vector<DeviceControl> controls_;  // the mapped controls the device has
  int32_t exposure_auto_on_ = -1;        // V4L2_CID_EXPOSURE_AUTO value for "auto"; -1: none
  bool exposure_manual_ok_ = false;      // the menu has V4L2_EXPOSURE_MANUAL
  WireFormat wire_;                      // set by Configure()

  // Streaming state, owned by the app thread while the capture thread is stopped.
  std::vector<MappedBuffer> buffers_;    // driver buffers mapped into this process
  bool buffers_requested_ = false;       // REQBUFS succeeded; undo with REQBUFS(0)
  bool stream_on_ = false;               // STREAMON succeeded
  std::shared_ptr<BufferPool> pool_;     // converted frames handed to the app
  std::unique_ptr<FrameQueue> queue_;    // capture thread -> Next()
  std::thread capture_thread_;
  std::atomic<bool> stop_requested_{false};
  // Capture-thread state for sequence numbers.
  bool have_sequence_ = false;
  uint32_t last_driver_sequence_ = 0;
  uint64_t sequence_ = 0;

  std::atomic<uint64_t> delivered_{0};  // frames returned by Next()
  std::atomic<uint64_t> dropped_{0};    // pool or queue full, or skipped by the driver
  std::atomic<uint64_t> errors_{0};     // damaged buffers and failed dequeues
};

// The kAny order for a requested size (0 x 0: the device's current size); see
// the top of this file.
std::vector<PixelFormat> V4l2FormatPreference(int width, int height);

// Lists the capture devices among `dev_dir`/video* (VIDIOC_QUERYCAP), in
// numeric order. Nodes that are not capture devices (UVC metadata nodes) are
// skipped; nodes that cannot be opened are listed with the reason. An empty
// list when there is none.
StatusOr<std::vector<DeviceInfo>> EnumerateV4l2Devices(V4l2Syscalls& syscalls, const std::string& dev_dir = "/dev");

// The "v4l2" backend over `syscalls`, enumerating `dev_dir`; MakeV4l2Backend()
// is this with libv4l2 and "/dev".
Backend MakeV4l2Backend(std::shared_ptr<V4l2Syscalls> syscalls, std::string dev_dir);

}  // namespace viewsphere
