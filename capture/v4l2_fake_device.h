// A simulated V4L2 camera behind the V4l2Syscalls table, for tests on machines
// with no /dev/video* (no kernel modules, so no vivid or v4l2loopback).
// It answers the ioctls a capture client uses (QUERYCAP, ENUM_FMT,
// ENUM_FRAMESIZES, ENUM_FRAMEINTERVALS, G/S/TRY_FMT, G/S_PARM, REQBUFS,
// QUERYBUF, QBUF, DQBUF, STREAMON/OFF, QUERYCTRL, QUERYMENU, G/S_CTRL) with
// the kernel's errno conventions. Its buffers live in a memfd, so the client's
// mmap is a real mapping. Frames are produced on a fixed schedule from the
// frame interval (no thread: Poll and DQBUF produce what is due) and show a
// known pattern with the frame number encoded, in MJPEG (cv::imencode), YUYV,
// RGB24, BGR24 or GREY. Tests can unplug the device (ENODEV / POLLERR from
// then on), make open() fail with EBUSY, corrupt frames, and make it report
// padded rows (Options::row_padding) or a broken bytesperline / sizeimage.
#pragma once

#include <linux/videodev2.h>

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/status.h"
#include "capture/v4l2_syscalls.h"

namespace viewsphere {

// One pixel format the fake offers, with its frame sizes and rates.
struct FakeV4l2Format {
  uint32_t fourcc = V4L2_PIX_FMT_YUYV;  // V4L2_PIX_FMT_{MJPEG,YUYV,RGB24,BGR24,GREY}
  std::vector<cv::Size> sizes;          // discrete sizes; empty: the stepwise range below
  cv::Size min_size;                    // stepwise range (used when `sizes` is empty)
  cv::Size max_size;
  cv::Size step;
  std::vector<double> frame_rates = {30.0};  // offered at every size, frames per second
  bool emulated = false;                     // V4L2_FMT_FLAG_EMULATED (a libv4l2 conversion)
};

enum class FakeCorruption {
  kGarbage,    // random bytes (for MJPEG between start and end-of-image markers)
  kTruncated,  // the first half of the frame only
};

class FakeV4l2Device {
 public:
  struct Options {
    std::string card = "Fake V4L2 Camera";  // VIDIOC_QUERYCAP card name
    std::string driver = "fake_v4l2";       // VIDIOC_QUERYCAP driver name
    // false: a node without V4L2_CAP_VIDEO_CAPTURE (like UVC's metadata node).
    bool video_capture = true;
    // Offered formats, in ENUM_FMT order; the first size/rate of the first
    // format is the power-on format.
    std::vector<FakeV4l2Format> formats = DefaultFormats();
    int jpeg_quality = 90;  // cv::imencode quality of MJPEG frames
    // Driver buffers: REQBUFS clamps the requested count to [1, max_buffers].
    int max_buffers = 16;
    // Non-empty: TRY_FMT/S_FMT answer this size whatever was asked and
    // enumerated, like a driver that ignores the request.
    cv::Size forced_size;
    // Row padding of the uncompressed formats, as hardware with aligned rows
    // has: G/S/TRY_FMT report bytesperline = width x bytes per pixel +
    // row_padding (sizeimage = bytesperline x height), frames are written row
    // by row at that stride and every padding byte is kPaddingByte, so a reader
    // that assumes packed rows gets visibly wrong pixels.
    uint32_t row_padding = 0;
    // A broken driver: values > 0 replace the bytesperline / sizeimage that
    // G/S/TRY_FMT report for uncompressed formats (e.g. less than width x
    // bytes per pixel). The fake never writes outside a buffer: a frame whose
    // rows do not fit what is reported is returned with V4L2_BUF_FLAG_ERROR.
    uint32_t reported_bytesperline = 0;
    uint32_t reported_sizeimage = 0;

    // MJPEG 320x240/640x480/1280x720 at 60/30/15 fps, YUYV 320x240/640x480 at
    // 60/30 fps, RGB24 320x240 at 60/30 fps.
    static std::vector<FakeV4l2Format> DefaultFormats();
    Status Check() const;
  };

  explicit FakeV4l2Device(Options options);
  ~FakeV4l2Device();
  FakeV4l2Device(const FakeV4l2Device&) = delete;
  FakeV4l2Device& operator=(const FakeV4l2Device&) = delete;

  // Test hooks.
  // From now on every ioctl and mmap fails with ENODEV, Poll reports
  // POLLERR|POLLHUP and open() finds no node (ENOENT). Wakes blocked waiters.
  void Unplug();
  // open() fails with EBUSY while set.
  void SetBusyOnOpen(bool busy);
  // The next `count` produced frames are damaged as `kind` says.
  void CorruptNextFrames(int count, FakeCorruption kind);

  // Observers (thread-safe).
  uint32_t fourcc() const;
  cv::Size size() const;
  double frame_rate() const;          // the current frame interval as fps
  int s_parm_calls() const;           // successful VIDIOC_S_PARM calls
  bool streaming() const;
  int open_handles() const;           // file handles not yet closed
  int live_mappings() const;          // client mmaps not yet munmapped
  int allocated_buffers() const;      // buffers from the last REQBUFS (0: none)
  uint64_t frames_produced() const;   // frames filled into buffers since STREAMON
  int32_t control(uint32_t cid) const;  // current raw value; VS_CHECKs the cid exists

  // The BGR frame that frame `frame_number` shows at `size`: a top band of 16
  // black/white cells with the frame number in binary (most significant bit
  // first) and two rows of eight colour bars below it, the lower row in reverse
  // order. Region edges fall on multiples of 2 for sizes that are multiples
  // of 16, so YUYV's chroma subsampling does not blur them.
  static cv::Mat Pattern(cv::Size size, uint64_t frame_number);
  // Reads the frame number back from a (possibly lossy) BGR copy of Pattern;
  // -1 when a cell is neither clearly black nor clearly white.
  static int64_t ReadFrameNumber(const cv::Mat& bgr);
  // The pixels of Pattern(size, frame_number) as an uncompressed `fourcc`
  // (YUYV, RGB24, BGR24, GREY) carries them, one row of the Mat per image row,
  // packed (CV_8UC2, CV_8UC3, CV_8UC3, CV_8UC1). Frames are these rows written
  // at the reported bytesperline.
  static cv::Mat WirePixels(uint32_t fourcc, cv::Size size, uint64_t frame_number);
  // What Options::row_padding fills the bytes between rows with.
  static constexpr uint8_t kPaddingByte = 0xA5;

 private:
  friend class FakeV4l2Syscalls;
  struct Buffer {
    uint32_t bytesused = 0;
    uint32_t flags = 0;  // V4L2_BUF_FLAG_ERROR when the frame could not be filled
    uint32_t sequence = 0;
    int64_t timestamp_ns = 0;
    bool queued = false;  // owned by the driver, waiting to be filled
    bool done = false;    // filled, waiting for DQBUF
  };
  struct Control {
    v4l2_queryctrl info{};
    int32_t value = 0;
  };

  // Entry points for FakeV4l2Syscalls, errno convention.
  int OpenHandle(int fd);
  void CloseHandle(int fd);
  int Ioctl(int fd, bool nonblocking, unsigned long request, void* arg);
  void* Mmap(void* addr, size_t length, int prot, int flags, off_t offset);
  int Munmap(void* addr, size_t length);
  // poll(2) revents for one handle, waiting up to `timeout_ms` (< 0: forever).
  short Poll(short events, int timeout_ms);

  // Ioctl handlers; the mutex is held.
  int QueryCap(v4l2_capability* cap) const;
  int EnumFmt(v4l2_fmtdesc* desc) const;
  int EnumFrameSizes(v4l2_frmsizeenum* sizes) const;
  int EnumFrameIntervals(v4l2_frmivalenum* intervals) const;
  int TryFormat(v4l2_format* format) const;
  int SetFormat(v4l2_format* format);
  int GetParm(v4l2_streamparm* parm) const;
  int SetParm(v4l2_streamparm* parm);
  int RequestBuffers(int fd, v4l2_requestbuffers* request);
  int QueryBuffer(v4l2_buffer* buffer) const;
  int QueueBuffer(int fd, v4l2_buffer* buffer);
  int DequeueBuffer(std::unique_lock<std::mutex>& lock, int fd, bool nonblocking, v4l2_buffer* buffer);
  int StreamOn(int fd, const int* type);
  int StreamOff(int fd, const int* type);
  int QueryControl(v4l2_queryctrl* query) const;
  int QueryMenu(v4l2_querymenu* menu) const;
  int GetControl(v4l2_control* control) const;
  int SetControl(v4l2_control* control);

  const FakeV4l2Format* FindFormat(uint32_t fourcc) const;
  cv::Size NearestSize(const FakeV4l2Format& format, cv::Size wanted) const;
  bool OffersSize(const FakeV4l2Format& format, cv::Size size) const;
  void FreeBuffers();
  void StopStreaming();
  void FillBuffer(int index, uint64_t frame_number, int64_t timestamp_ns);
  // Fills queued buffers with every frame whose time has come; frames due
  // while no buffer is queued are dropped, as a driver would.
  void ProduceDueFrames(int64_t now_ns);
  int64_t FrameIntervalNs() const;
  void DriftAutoControls(uint64_t frame_number);
  void FillFormat(v4l2_format* format, const FakeV4l2Format& offered, cv::Size size) const;

  const Options options_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  bool unplugged_ = false;
  bool busy_on_open_ = false;
  std::set<int> handles_;

  // Current format and frame interval.
  uint32_t fourcc_ = 0;
  cv::Size size_;
  uint32_t bytesperline_ = 0;
  uint32_t sizeimage_ = 0;
  v4l2_fract timeperframe_{1, 30};
  int s_parm_calls_ = 0;

  // Buffers: one memfd holding `buffers_.size()` page-aligned slots.
  int owner_fd_ = -1;
  int memfd_ = -1;
  uint8_t* memory_ = nullptr;
  size_t buffer_stride_ = 0;
  std::vector<Buffer> buffers_;
  std::vector<int> queue_order_;  // queued buffer indices, oldest first
  std::vector<int> done_order_;   // filled buffer indices, oldest first
  std::map<void*, size_t> client_mappings_;
  bool streaming_ = false;
  int64_t next_frame_ns_ = 0;
  uint64_t next_frame_number_ = 0;
  uint64_t frames_produced_ = 0;
  int corrupt_remaining_ = 0;
  FakeCorruption corrupt_kind_ = FakeCorruption::kGarbage;

  std::map<uint32_t, Control> controls_;
};

// The syscall table that routes device paths to fake devices. Open returns a
// real (otherwise unused) file descriptor, so numbers never collide with the
// process's other files; calls on descriptors it did not open fail with EBADF.
class FakeV4l2Syscalls : public V4l2Syscalls {
 public:
  ~FakeV4l2Syscalls() override;
  void AddDevice(const std::string& path, std::shared_ptr<FakeV4l2Device> device);

  int Open(const char* path, int flags) override;
  int Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) override;
  int Munmap(void* addr, size_t length) override;
  int Poll(pollfd* fds, nfds_t nfds, int timeout_ms) override;

 private:
  struct Handle {
    std::shared_ptr<FakeV4l2Device> device;
    bool nonblocking = false;
  };
  bool Lookup(int fd, Handle* handle) const;

  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<FakeV4l2Device>> devices_;
  std::map<int, Handle> handles_;
  std::map<void*, std::shared_ptr<FakeV4l2Device>> mappings_;
};

}  // namespace viewsphere
