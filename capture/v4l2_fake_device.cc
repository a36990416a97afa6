#include "capture/v4l2_fake_device.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numeric>
#include <random>
#include <thread>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace viewsphere {

namespace {

int64_t MonotonicNowNs() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<int64_t>(now.tv_sec) * 1000000000 + now.tv_nsec;
}

std::chrono::steady_clock::time_point SteadyFromNs(int64_t ns) {
  // libstdc++'s steady_clock is CLOCK_MONOTONIC.
  return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(ns));
}

int Fail(int error) {
  errno = error;
  return -1;
}

v4l2_fract IntervalFromFps(double fps) {
  uint32_t numerator = 1000;
  uint32_t denominator = static_cast<uint32_t>(std::lround(fps * 1000.0));
  uint32_t divisor = std::gcd(numerator, denominator);
  return v4l2_fract{numerator / divisor, denominator / divisor};
}

double FpsFromInterval(const v4l2_fract& interval) {
  if (interval.numerator == 0) return 0.0;
  return static_cast<double>(interval.denominator) / interval.numerator;
}

double NearestRate(const std::vector<double>& rates, double wanted) {
  double best = rates.front();
  for (double rate : rates)
    if (std::abs(rate - wanted) < std::abs(best - wanted) ||
        (std::abs(rate - wanted) == std::abs(best - wanted) && rate > best))
      best = rate;
  return best;
}

bool IsCaptureType(uint32_t type) { return type == V4L2_BUF_TYPE_VIDEO_CAPTURE; }

// Colour bars of the pattern, BGR.
constexpr std::array<std::array<uint8_t, 3>, 8> kBars = {{
    {0, 0, 255},      // red
    {0, 255, 0},      // green
    {255, 0, 0},      // blue
    {0, 255, 255},    // yellow
    {255, 255, 0},    // cyan
    {255, 0, 255},    // magenta
    {0, 128, 255},    // orange
    {128, 128, 128},  // grey
}};
constexpr int kFrameNumberBits = 16;

int EvenFloor(int v) { return v & ~1; }

struct PatternLayout {
  int band_rows;  // rows of the frame-number band
  int split_row;  // first row of the reversed bars
};

PatternLayout Layout(cv::Size size) {
  PatternLayout layout;
  layout.band_rows = EvenFloor(size.height / 4);
  layout.split_row = EvenFloor(layout.band_rows + (size.height - layout.band_rows) / 2);
  return layout;
}

int CellStart(int index, int cells, int width) { return index == cells ? width : EvenFloor(index * width / cells); }

}  // namespace

std::vector<FakeV4l2Format> FakeV4l2Device::Options::DefaultFormats() {
  FakeV4l2Format mjpeg;
  mjpeg.fourcc = V4L2_PIX_FMT_MJPEG;
  mjpeg.sizes = {{320, 240}, {640, 480}, {1280, 720}};
  mjpeg.frame_rates = {60.0, 30.0, 15.0};
  FakeV4l2Format yuyv;
  yuyv.fourcc = V4L2_PIX_FMT_YUYV;
  yuyv.sizes = {{320, 240}, {640, 480}};
  yuyv.frame_rates = {60.0, 30.0};
  FakeV4l2Format rgb;
  rgb.fourcc = V4L2_PIX_FMT_RGB24;
  rgb.sizes = {{320, 240}};
  rgb.frame_rates = {60.0, 30.0};
  return {mjpeg, yuyv, rgb};
}

Status FakeV4l2Device::Options::Check() const {
  if (formats.empty()) return Status(StatusCode::kInvalidArgument, "fake V4L2 device needs at least one format");
  for (const FakeV4l2Format& format : formats) {
    switch (format.fourcc) {
      case V4L2_PIX_FMT_MJPEG: case V4L2_PIX_FMT_YUYV: case V4L2_PIX_FMT_RGB24:
      case V4L2_PIX_FMT_BGR24: case V4L2_PIX_FMT_GREY: break;
      default: return Status(StatusCode::kInvalidArgument, "fake V4L2 device: unsupported fourcc");
    }
    if (format.frame_rates.empty()) return Status(StatusCode::kInvalidArgument, "fake V4L2 format needs frame rates");
    for (double rate : format.frame_rates)
      if (!(rate > 0.0)) return Status(StatusCode::kInvalidArgument, "fake V4L2 frame rates must be > 0");
    std::vector<cv::Size> sizes = format.sizes;
    if (sizes.empty()) {
      if (format.step.width <= 0 || format.step.height <= 0 || format.min_size.width <= 0 ||
          format.min_size.height <= 0 || format.max_size.width < format.min_size.width ||
          format.max_size.height < format.min_size.height)
        return Status(StatusCode::kInvalidArgument, "fake V4L2 format needs sizes or a valid stepwise range");
      sizes = {format.min_size, format.max_size};
    }
    for (const cv::Size& size : sizes)
      if (size.width < 16 || size.height < 8 || size.width % 2 || size.height % 2)
        return Status(StatusCode::kInvalidArgument, "fake V4L2 sizes must be even and at least 16x8");
  }
  if (jpeg_quality < 1 || jpeg_quality > 100)
    return Status(StatusCode::kInvalidArgument, "fake V4L2 jpeg_quality must be in [1, 100]");
  if (max_buffers < 1) return Status(StatusCode::kInvalidArgument, "fake V4L2 max_buffers must be >= 1");
  if (!forced_size.empty() && (forced_size.width % 2 || forced_size.height % 2))
    return Status(StatusCode::kInvalidArgument, "fake V4L2 forced_size must be even");
  if (row_padding > 4096) return Status(StatusCode::kInvalidArgument, "fake V4L2 row_padding must be <= 4096");
  return Status::Ok();
}

FakeV4l2Device::FakeV4l2Device(Options options) : options_(std::move(options)) {
  Status check = options_.Check();
  VS_CHECK_MSG(check.ok(), check.message());
  const FakeV4l2Format& first = options_.formats.front();
  v4l2_format format{};
  FillFormat(&format, first, first.sizes.empty() ? first.min_size : first.sizes.front());
  fourcc_ = format.fmt.pix.pixelformat;
  size_ = cv::Size(format.fmt.pix.width, format.fmt.pix.height);
  bytesperline_ = format.fmt.pix.bytesperline;
  sizeimage_ = format.fmt.pix.sizeimage;
  timeperframe_ = IntervalFromFps(first.frame_rates.front());

  auto add = [this](uint32_t id, uint32_t type, const char* name, int32_t min, int32_t max, int32_t step,
                    int32_t default_value) {
    Control control;
    control.info.id = id;
    control.info.type = type;
    std::snprintf(reinterpret_cast<char*>(control.info.name), sizeof(control.info.name), "%s", name);
    control.info.minimum = min;
    control.info.maximum = max;
    control.info.step = step;
    control.info.default_value = default_value;
    control.value = default_value;
    controls_[id] = control;
  };
  // Ranges as a typical UVC webcam reports them.
  add(V4L2_CID_EXPOSURE_AUTO, V4L2_CTRL_TYPE_MENU, "Auto Exposure", 0, 3, 1, V4L2_EXPOSURE_APERTURE_PRIORITY);
  add(V4L2_CID_EXPOSURE_ABSOLUTE, V4L2_CTRL_TYPE_INTEGER, "Exposure Time, Absolute", 3, 2047, 1, 156);
  add(V4L2_CID_GAIN, V4L2_CTRL_TYPE_INTEGER, "Gain", 0, 255, 1, 64);
  add(V4L2_CID_FOCUS_ABSOLUTE, V4L2_CTRL_TYPE_INTEGER, "Focus, Absolute", 0, 250, 5, 0);
  add(V4L2_CID_FOCUS_AUTO, V4L2_CTRL_TYPE_BOOLEAN, "Focus, Automatic Continuous", 0, 1, 1, 1);
  add(V4L2_CID_WHITE_BALANCE_TEMPERATURE, V4L2_CTRL_TYPE_INTEGER, "White Balance Temperature", 2800, 6500, 10,
      4600);
  add(V4L2_CID_AUTO_WHITE_BALANCE, V4L2_CTRL_TYPE_BOOLEAN, "White Balance, Automatic", 0, 1, 1, 1);
}

FakeV4l2Device::~FakeV4l2Device() {
  std::lock_guard<std::mutex> lock(mutex_);
  FreeBuffers();
}

void FakeV4l2Device::Unplug() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    unplugged_ = true;
  }
  changed_.notify_all();
}

void FakeV4l2Device::SetBusyOnOpen(bool busy) {
  std::lock_guard<std::mutex> lock(mutex_);
  busy_on_open_ = busy;
}

void FakeV4l2Device::CorruptNextFrames(int count, FakeCorruption kind) {
  std::lock_guard<std::mutex> lock(mutex_);
  corrupt_remaining_ = count;
  corrupt_kind_ = kind;
}

uint32_t FakeV4l2Device::fourcc() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return fourcc_;
}

cv::Size FakeV4l2Device::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return size_;
}

double FakeV4l2Device::frame_rate() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return FpsFromInterval(timeperframe_);
}

int FakeV4l2Device::s_parm_calls() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return s_parm_calls_;
}

bool FakeV4l2Device::streaming() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return streaming_;
}

int FakeV4l2Device::open_handles() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(handles_.size());
}

int FakeV4l2Device::live_mappings() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(client_mappings_.size());
}

int FakeV4l2Device::allocated_buffers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(buffers_.size());
}

uint64_t FakeV4l2Device::frames_produced() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return frames_produced_;
}

int32_t FakeV4l2Device::control(uint32_t cid) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = controls_.find(cid);
  VS_CHECK_MSG(it != controls_.end(), "the fake V4L2 device has no such control");
  return it->second.value;
}

cv::Mat FakeV4l2Device::Pattern(cv::Size size, uint64_t frame_number) {
  cv::Mat image(size, CV_8UC3, cv::Scalar(0, 0, 0));
  PatternLayout layout = Layout(size);
  for (int bit = 0; bit < kFrameNumberBits; ++bit) {
    bool set = (frame_number >> (kFrameNumberBits - 1 - bit)) & 1u;
    int x0 = CellStart(bit, kFrameNumberBits, size.width);
    int x1 = CellStart(bit + 1, kFrameNumberBits, size.width);
    if (set) image(cv::Rect(x0, 0, x1 - x0, layout.band_rows)).setTo(cv::Scalar(255, 255, 255));
  }
  for (int bar = 0; bar < 8; ++bar) {
    int x0 = CellStart(bar, 8, size.width);
    int x1 = CellStart(bar + 1, 8, size.width);
    const auto& top = kBars[bar];
    const auto& bottom = kBars[7 - bar];
    image(cv::Rect(x0, layout.band_rows, x1 - x0, layout.split_row - layout.band_rows))
        .setTo(cv::Scalar(top[0], top[1], top[2]));
    image(cv::Rect(x0, layout.split_row, x1 - x0, size.height - layout.split_row))
        .setTo(cv::Scalar(bottom[0], bottom[1], bottom[2]));
  }
  return image;
}

int64_t FakeV4l2Device::ReadFrameNumber(const cv::Mat& bgr) {
  if (bgr.empty() || bgr.type() != CV_8UC3) return -1;
  PatternLayout layout = Layout(bgr.size());
  int64_t number = 0;
  for (int bit = 0; bit < kFrameNumberBits; ++bit) {
    int x0 = CellStart(bit, kFrameNumberBits, bgr.cols);
    int x1 = CellStart(bit + 1, kFrameNumberBits, bgr.cols);
    // The inner half of the cell, away from compression ringing at its edges.
    cv::Rect inner(x0 + (x1 - x0) / 4, layout.band_rows / 4, std::max(1, (x1 - x0) / 2),
                   std::max(1, layout.band_rows / 2));
    cv::Scalar mean = cv::mean(bgr(inner));
    double level = (mean[0] + mean[1] + mean[2]) / 3.0;
    if (level > 192.0) number = (number << 1) | 1;
    else if (level < 64.0) number <<= 1;
    else return -1;
  }
  return number;
}

cv::Mat FakeV4l2Device::WirePixels(uint32_t fourcc, cv::Size size, uint64_t frame_number) {
  const cv::Mat bgr = Pattern(size, frame_number);
  cv::Mat wire;
  switch (fourcc) {
    case V4L2_PIX_FMT_YUYV: {
      // OpenCV 4.6 encodes I420 but not YUYV: repack the planes.
      cv::Mat i420;
      cv::cvtColor(bgr, i420, cv::COLOR_BGR2YUV_I420);
      const int w = size.width, h = size.height;
      const uint8_t* y_plane = i420.ptr<uint8_t>();
      const uint8_t* u_plane = y_plane + w * h;
      const uint8_t* v_plane = u_plane + (w / 2) * (h / 2);
      wire.create(size, CV_8UC2);
      for (int y = 0; y < h; ++y) {
        uint8_t* row = wire.ptr<uint8_t>(y);
        const uint8_t* luma = y_plane + static_cast<size_t>(y) * w;
        const uint8_t* u = u_plane + static_cast<size_t>(y / 2) * (w / 2);
        const uint8_t* v = v_plane + static_cast<size_t>(y / 2) * (w / 2);
        for (int x = 0; x < w; x += 2) {
          row[2 * x + 0] = luma[x];
          row[2 * x + 1] = u[x / 2];
          row[2 * x + 2] = luma[x + 1];
          row[2 * x + 3] = v[x / 2];
        }
      }
      break;
    }
    case V4L2_PIX_FMT_RGB24: cv::cvtColor(bgr, wire, cv::COLOR_BGR2RGB); break;
    case V4L2_PIX_FMT_BGR24: wire = bgr; break;
    case V4L2_PIX_FMT_GREY: cv::cvtColor(bgr, wire, cv::COLOR_BGR2GRAY); break;
    default: VS_CHECK_MSG(false, "WirePixels: not an uncompressed fake fourcc");
  }
  return wire;
}

int FakeV4l2Device::OpenHandle(int fd) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (unplugged_) return Fail(ENOENT);
  if (busy_on_open_) return Fail(EBUSY);
  handles_.insert(fd);
  return 0;
}

void FakeV4l2Device::CloseHandle(int fd) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    handles_.erase(fd);
    // Closing the owning handle releases the queue, as vb2 does.
    if (fd == owner_fd_) {
      StopStreaming();
      FreeBuffers();
    }
  }
  changed_.notify_all();
}

int FakeV4l2Device::Ioctl(int fd, bool nonblocking, unsigned long request, void* arg) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (unplugged_) return Fail(ENODEV);
  if (arg == nullptr) return Fail(EFAULT);
  switch (request) {
    case VIDIOC_QUERYCAP: return QueryCap(static_cast<v4l2_capability*>(arg));
    case VIDIOC_ENUM_FMT: return EnumFmt(static_cast<v4l2_fmtdesc*>(arg));
    case VIDIOC_ENUM_FRAMESIZES: return EnumFrameSizes(static_cast<v4l2_frmsizeenum*>(arg));
    case VIDIOC_ENUM_FRAMEINTERVALS: return EnumFrameIntervals(static_cast<v4l2_frmivalenum*>(arg));
    case VIDIOC_G_FMT: {
      auto* format = static_cast<v4l2_format*>(arg);
      if (!IsCaptureType(format->type)) return Fail(EINVAL);
      FillFormat(format, *FindFormat(fourcc_), size_);
      return 0;
    }
    case VIDIOC_TRY_FMT: return TryFormat(static_cast<v4l2_format*>(arg));
    case VIDIOC_S_FMT: return SetFormat(static_cast<v4l2_format*>(arg));
    case VIDIOC_G_PARM: return GetParm(static_cast<v4l2_streamparm*>(arg));
    case VIDIOC_S_PARM: return SetParm(static_cast<v4l2_streamparm*>(arg));
    case VIDIOC_REQBUFS: return RequestBuffers(fd, static_cast<v4l2_requestbuffers*>(arg));
    case VIDIOC_QUERYBUF: return QueryBuffer(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_QBUF: {
      int result = QueueBuffer(fd, static_cast<v4l2_buffer*>(arg));
      lock.unlock();
      changed_.notify_all();
      return result;
    }
    case VIDIOC_DQBUF: return DequeueBuffer(lock, fd, nonblocking, static_cast<v4l2_buffer*>(arg));
    case VIDIOC_STREAMON: return StreamOn(fd, static_cast<const int*>(arg));
    case VIDIOC_STREAMOFF: {
      int result = StreamOff(fd, static_cast<const int*>(arg));
      lock.unlock();
      changed_.notify_all();
      return result;
    }
    case VIDIOC_QUERYCTRL: return QueryControl(static_cast<v4l2_queryctrl*>(arg));
    case VIDIOC_QUERYMENU: return QueryMenu(static_cast<v4l2_querymenu*>(arg));
    case VIDIOC_G_CTRL: return GetControl(static_cast<v4l2_control*>(arg));
    case VIDIOC_S_CTRL: return SetControl(static_cast<v4l2_control*>(arg));
    default: return Fail(ENOTTY);
  }
}

int FakeV4l2Device::QueryCap(v4l2_capability* cap) const {
  std::memset(cap, 0, sizeof(*cap));
  std::snprintf(reinterpret_cast<char*>(cap->driver), sizeof(cap->driver), "%s", options_.driver.c_str());
  std::snprintf(reinterpret_cast<char*>(cap->card), sizeof(cap->card), "%s", options_.card.c_str());
  std::snprintf(reinterpret_cast<char*>(cap->bus_info), sizeof(cap->bus_info), "fake:%s", options_.card.c_str());
  cap->version = (6u << 16) | (1u << 8);
  cap->device_caps = (options_.video_capture ? V4L2_CAP_VIDEO_CAPTURE : V4L2_CAP_META_CAPTURE) |
                     V4L2_CAP_STREAMING;
  cap->capabilities = cap->device_caps | V4L2_CAP_DEVICE_CAPS;
  return 0;
}

int FakeV4l2Device::EnumFmt(v4l2_fmtdesc* desc) const {
  if (!IsCaptureType(desc->type) || !options_.video_capture) return Fail(EINVAL);
  if (desc->index >= options_.formats.size()) return Fail(EINVAL);
  const FakeV4l2Format& format = options_.formats[desc->index];
  uint32_t index = desc->index;
  uint32_t type = desc->type;
  std::memset(desc, 0, sizeof(*desc));
  desc->index = index;
  desc->type = type;
  desc->pixelformat = format.fourcc;
  desc->flags = (format.fourcc == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0) |
                (format.emulated ? V4L2_FMT_FLAG_EMULATED : 0);
  std::snprintf(reinterpret_cast<char*>(desc->description), sizeof(desc->description), "%c%c%c%c",
                format.fourcc & 0xff, (format.fourcc >> 8) & 0xff, (format.fourcc >> 16) & 0xff,
                (format.fourcc >> 24) & 0xff);
  return 0;
}

int FakeV4l2Device::EnumFrameSizes(v4l2_frmsizeenum* sizes) const {
  const FakeV4l2Format* format = FindFormat(sizes->pixel_format);
  if (format == nullptr) return Fail(EINVAL);
  if (format->sizes.empty()) {
    if (sizes->index != 0) return Fail(EINVAL);
    sizes->type = V4L2_FRMSIZE_TYPE_STEPWISE;
    sizes->stepwise.min_width = format->min_size.width;
    sizes->stepwise.max_width = format->max_size.width;
    sizes->stepwise.step_width = format->step.width;
    sizes->stepwise.min_height = format->min_size.height;
    sizes->stepwise.max_height = format->max_size.height;
    sizes->stepwise.step_height = format->step.height;
    return 0;
  }
  if (sizes->index >= format->sizes.size()) return Fail(EINVAL);
  sizes->type = V4L2_FRMSIZE_TYPE_DISCRETE;
  sizes->discrete.width = format->sizes[sizes->index].width;
  sizes->discrete.height = format->sizes[sizes->index].height;
  return 0;
}

int FakeV4l2Device::EnumFrameIntervals(v4l2_frmivalenum* intervals) const {
  const FakeV4l2Format* format = FindFormat(intervals->pixel_format);
  if (format == nullptr) return Fail(EINVAL);
  if (!OffersSize(*format, cv::Size(intervals->width, intervals->height))) return Fail(EINVAL);
  if (intervals->index >= format->frame_rates.size()) return Fail(EINVAL);
  intervals->type = V4L2_FRMIVAL_TYPE_DISCRETE;
  intervals->discrete = IntervalFromFps(format->frame_rates[intervals->index]);
  return 0;
}

int FakeV4l2Device::TryFormat(v4l2_format* format) const {
  if (!IsCaptureType(format->type)) return Fail(EINVAL);
  // Drivers adjust instead of failing: an unknown fourcc gets the first format.
  const FakeV4l2Format* offered = FindFormat(format->fmt.pix.pixelformat);
  if (offered == nullptr) offered = &options_.formats.front();
  cv::Size size = NearestSize(*offered, cv::Size(format->fmt.pix.width, format->fmt.pix.height));
  if (!options_.forced_size.empty()) size = options_.forced_size;
  FillFormat(format, *offered, size);
  return 0;
}

int FakeV4l2Device::SetFormat(v4l2_format* format) {
  if (!IsCaptureType(format->type)) return Fail(EINVAL);
  if (owner_fd_ != -1) return Fail(EBUSY);  // buffers allocated (maybe by another process)
  if (TryFormat(format) != 0) return -1;
  fourcc_ = format->fmt.pix.pixelformat;
  size_ = cv::Size(format->fmt.pix.width, format->fmt.pix.height);
  bytesperline_ = format->fmt.pix.bytesperline;
  sizeimage_ = format->fmt.pix.sizeimage;
  const FakeV4l2Format* offered = FindFormat(fourcc_);
  double rate = FpsFromInterval(timeperframe_);
  if (std::find(offered->frame_rates.begin(), offered->frame_rates.end(), rate) == offered->frame_rates.end())
    timeperframe_ = IntervalFromFps(offered->frame_rates.front());
  return 0;
}

int FakeV4l2Device::GetParm(v4l2_streamparm* parm) const {
  if (!IsCaptureType(parm->type)) return Fail(EINVAL);
  std::memset(&parm->parm, 0, sizeof(parm->parm));
  parm->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
  parm->parm.capture.timeperframe = timeperframe_;
  return 0;
}

int FakeV4l2Device::SetParm(v4l2_streamparm* parm) {
  if (!IsCaptureType(parm->type)) return Fail(EINVAL);
  if (streaming_) return Fail(EBUSY);  // as uvcvideo
  const FakeV4l2Format* offered = FindFormat(fourcc_);
  double wanted = FpsFromInterval(parm->parm.capture.timeperframe);
  double rate = wanted > 0.0 ? NearestRate(offered->frame_rates, wanted) : offered->frame_rates.front();
  timeperframe_ = IntervalFromFps(rate);
  ++s_parm_calls_;
  return GetParm(parm);
}

int FakeV4l2Device::RequestBuffers(int fd, v4l2_requestbuffers* request) {
  if (!IsCaptureType(request->type) || request->memory != V4L2_MEMORY_MMAP) return Fail(EINVAL);
  if (owner_fd_ != -1 && owner_fd_ != fd) return Fail(EBUSY);
  if (streaming_) return Fail(EBUSY);
  request->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
  FreeBuffers();
  if (request->count == 0) return 0;
  uint32_t count = std::clamp<uint32_t>(request->count, 1, static_cast<uint32_t>(options_.max_buffers));
  size_t page = static_cast<size_t>(sysconf(_SC_PAGESIZE));
  buffer_stride_ = (sizeimage_ + page - 1) / page * page;
  int memfd = memfd_create("fake-v4l2-buffers", MFD_CLOEXEC);
  if (memfd < 0) return -1;
  if (ftruncate(memfd, static_cast<off_t>(buffer_stride_ * count)) != 0) {
    int error = errno;
    close(memfd);
    return Fail(error);
  }
  void* memory = mmap(nullptr, buffer_stride_ * count, PROT_READ | PROT_WRITE, MAP_SHARED, memfd, 0);
  if (memory == MAP_FAILED) {
    int error = errno;
    close(memfd);
    return Fail(error);
  }
  memfd_ = memfd;
  memory_ = static_cast<uint8_t*>(memory);
  buffers_.assign(count, Buffer());
  owner_fd_ = fd;
  request->count = count;
  return 0;
}

int FakeV4l2Device::QueryBuffer(v4l2_buffer* buffer) const {
  if (!IsCaptureType(buffer->type) || buffer->memory != V4L2_MEMORY_MMAP) return Fail(EINVAL);
  if (buffer->index >= buffers_.size()) return Fail(EINVAL);
  const Buffer& b = buffers_[buffer->index];
  buffer->length = sizeimage_;
  buffer->m.offset = static_cast<uint32_t>(buffer->index * buffer_stride_);
  buffer->bytesused = b.done ? b.bytesused : 0;
  buffer->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | (b.queued ? V4L2_BUF_FLAG_QUEUED : 0) |
                  (b.done ? V4L2_BUF_FLAG_DONE : 0);
  buffer->field = V4L2_FIELD_NONE;
  return 0;
}

int FakeV4l2Device::QueueBuffer(int fd, v4l2_buffer* buffer) {
  if (owner_fd_ != fd) return Fail(owner_fd_ == -1 ? EINVAL : EBUSY);
  if (!IsCaptureType(buffer->type) || buffer->memory != V4L2_MEMORY_MMAP) return Fail(EINVAL);
  if (buffer->index >= buffers_.size()) return Fail(EINVAL);
  Buffer& b = buffers_[buffer->index];
  if (b.queued || b.done) return Fail(EINVAL);
  b.queued = true;
  queue_order_.push_back(static_cast<int>(buffer->index));
  buffer->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_QUEUED;
  return 0;
}

int FakeV4l2Device::DequeueBuffer(std::unique_lock<std::mutex>& lock, int fd, bool nonblocking,
                                  v4l2_buffer* buffer) {
  if (owner_fd_ != fd) return Fail(owner_fd_ == -1 ? EINVAL : EBUSY);
  if (!IsCaptureType(buffer->type) || buffer->memory != V4L2_MEMORY_MMAP) return Fail(EINVAL);
  while (true) {
    if (unplugged_) return Fail(ENODEV);
    if (!streaming_) return Fail(EINVAL);
    ProduceDueFrames(MonotonicNowNs());
    if (!done_order_.empty()) break;
    if (nonblocking) return Fail(EAGAIN);
    changed_.wait_until(lock, SteadyFromNs(next_frame_ns_));
  }
  int index = done_order_.front();
  done_order_.erase(done_order_.begin());
  Buffer& b = buffers_[index];
  b.done = false;
  buffer->index = index;
  buffer->bytesused = b.bytesused;
  buffer->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | b.flags;
  buffer->field = V4L2_FIELD_NONE;
  buffer->timestamp.tv_sec = b.timestamp_ns / 1000000000;
  buffer->timestamp.tv_usec = (b.timestamp_ns % 1000000000) / 1000;
  buffer->sequence = b.sequence;
  buffer->m.offset = static_cast<uint32_t>(index * buffer_stride_);
  buffer->length = sizeimage_;
  return 0;
}

int FakeV4l2Device::StreamOn(int fd, const int* type) {
  if (owner_fd_ != fd) return Fail(owner_fd_ == -1 ? EINVAL : EBUSY);
  if (!IsCaptureType(static_cast<uint32_t>(*type))) return Fail(EINVAL);
  if (streaming_) return 0;
  streaming_ = true;
  next_frame_ns_ = MonotonicNowNs() + FrameIntervalNs();
  next_frame_number_ = 0;
  frames_produced_ = 0;
  return 0;
}

int FakeV4l2Device::StreamOff(int fd, const int* type) {
  if (owner_fd_ != fd) return Fail(owner_fd_ == -1 ? EINVAL : EBUSY);
  if (!IsCaptureType(static_cast<uint32_t>(*type))) return Fail(EINVAL);
  StopStreaming();
  return 0;
}

int FakeV4l2Device::QueryControl(v4l2_queryctrl* query) const {
  std::map<uint32_t, Control>::const_iterator it;
  if (query->id & V4L2_CTRL_FLAG_NEXT_CTRL) {
    it = controls_.upper_bound(query->id & ~V4L2_CTRL_FLAG_NEXT_CTRL);
  } else {
    it = controls_.find(query->id);
  }
  if (it == controls_.end()) return Fail(EINVAL);
  *query = it->second.info;
  auto automatic = [this](uint32_t cid) { return controls_.at(cid).value; };
  bool inactive = (it->first == V4L2_CID_EXPOSURE_ABSOLUTE &&
                   automatic(V4L2_CID_EXPOSURE_AUTO) != V4L2_EXPOSURE_MANUAL) ||
                  (it->first == V4L2_CID_FOCUS_ABSOLUTE && automatic(V4L2_CID_FOCUS_AUTO) != 0) ||
                  (it->first == V4L2_CID_WHITE_BALANCE_TEMPERATURE && automatic(V4L2_CID_AUTO_WHITE_BALANCE) != 0);
  if (inactive) query->flags |= V4L2_CTRL_FLAG_INACTIVE;
  return 0;
}

int FakeV4l2Device::QueryMenu(v4l2_querymenu* menu) const {
  // As UVC webcams: manual and aperture priority only.
  if (menu->id != V4L2_CID_EXPOSURE_AUTO) return Fail(EINVAL);
  const char* name = nullptr;
  if (menu->index == V4L2_EXPOSURE_MANUAL) name = "Manual Mode";
  else if (menu->index == V4L2_EXPOSURE_APERTURE_PRIORITY) name = "Aperture Priority Mode";
  if (name == nullptr) return Fail(EINVAL);
  std::snprintf(reinterpret_cast<char*>(menu->name), sizeof(menu->name), "%s", name);
  return 0;
}

int FakeV4l2Device::GetControl(v4l2_control* control) const {
  auto it = controls_.find(control->id);
  if (it == controls_.end()) return Fail(EINVAL);
  control->value = it->second.value;
  return 0;
}

int FakeV4l2Device::SetControl(v4l2_control* control) {
  auto it = controls_.find(control->id);
  if (it == controls_.end()) return Fail(EINVAL);
  const v4l2_queryctrl& info = it->second.info;
  // uvcvideo refuses manual values while the matching auto mode is on.
  uint32_t automatic = 0;
  if (control->id == V4L2_CID_EXPOSURE_ABSOLUTE) automatic = V4L2_CID_EXPOSURE_AUTO;
  if (control->id == V4L2_CID_FOCUS_ABSOLUTE) automatic = V4L2_CID_FOCUS_AUTO;
  if (control->id == V4L2_CID_WHITE_BALANCE_TEMPERATURE) automatic = V4L2_CID_AUTO_WHITE_BALANCE;
  if (automatic != 0) {
    int32_t mode = controls_.at(automatic).value;
    bool is_auto = automatic == V4L2_CID_EXPOSURE_AUTO ? mode != V4L2_EXPOSURE_MANUAL : mode != 0;
    if (is_auto) return Fail(EACCES);
  }
  int32_t value = control->value;
  if (info.type == V4L2_CTRL_TYPE_MENU) {
    v4l2_querymenu menu{};
    menu.id = control->id;
    menu.index = static_cast<uint32_t>(value);
    if (value < info.minimum || value > info.maximum || QueryMenu(&menu) != 0) return Fail(EINVAL);
  } else if (info.type == V4L2_CTRL_TYPE_BOOLEAN) {
    value = value != 0;
  } else {
    // v4l2-ctrls clamps integers into range and onto the step.
    value = std::clamp(value, info.minimum, info.maximum);
    value = info.minimum + (value - info.minimum + info.step / 2) / info.step * info.step;
    value = std::min(value, info.maximum);
  }
  it->second.value = value;
  control->value = value;
  return 0;
}

const FakeV4l2Format* FakeV4l2Device::FindFormat(uint32_t fourcc) const {
  for (const FakeV4l2Format& format : options_.formats)
    if (format.fourcc == fourcc) return &format;
  return nullptr;
}

cv::Size FakeV4l2Device::NearestSize(const FakeV4l2Format& format, cv::Size wanted) const {
  if (format.sizes.empty()) {
    auto snap = [](int v, int lo, int hi, int step) {
      v = std::clamp(v, lo, hi);
      return std::min(hi, lo + (v - lo + step / 2) / step * step);
    };
    return cv::Size(snap(wanted.width, format.min_size.width, format.max_size.width, format.step.width),
                    snap(wanted.height, format.min_size.height, format.max_size.height, format.step.height));
  }
  cv::Size best = format.sizes.front();
  for (const cv::Size& size : format.sizes)
    if (std::abs(size.width - wanted.width) + std::abs(size.height - wanted.height) <
        std::abs(best.width - wanted.width) + std::abs(best.height - wanted.height))
      best = size;
  return best;
}

bool FakeV4l2Device::OffersSize(const FakeV4l2Format& format, cv::Size size) const {
  if (format.sizes.empty()) return NearestSize(format, size) == size;
  return std::find(format.sizes.begin(), format.sizes.end(), size) != format.sizes.end();
}

void FakeV4l2Device::FillFormat(v4l2_format* format, const FakeV4l2Format& offered, cv::Size size) const {
  uint32_t type = format->type == 0 ? static_cast<uint32_t>(V4L2_BUF_TYPE_VIDEO_CAPTURE) : format->type;
  std::memset(&format->fmt, 0, sizeof(format->fmt));
  format->type = type;
  v4l2_pix_format& pix = format->fmt.pix;
  pix.width = size.width;
  pix.height = size.height;
  pix.pixelformat = offered.fourcc;
  pix.field = V4L2_FIELD_NONE;
  uint32_t packed = 0;  // bytes of one row without padding; 0: compressed
  switch (offered.fourcc) {
    case V4L2_PIX_FMT_YUYV: packed = size.width * 2; break;
    case V4L2_PIX_FMT_RGB24: case V4L2_PIX_FMT_BGR24: packed = size.width * 3; break;
    case V4L2_PIX_FMT_GREY: packed = size.width; break;
    default: break;
  }
  if (packed == 0) {
    pix.bytesperline = 0;
    pix.sizeimage = std::max<uint32_t>(size.width * size.height * 2, 65536);
  } else {
    pix.bytesperline = options_.reported_bytesperline > 0 ? options_.reported_bytesperline
                                                          : packed + options_.row_padding;
    pix.sizeimage = options_.reported_sizeimage > 0 ? options_.reported_sizeimage : pix.bytesperline * size.height;
  }
  pix.colorspace = offered.fourcc == V4L2_PIX_FMT_MJPEG ? V4L2_COLORSPACE_JPEG : V4L2_COLORSPACE_SRGB;
}

void FakeV4l2Device::FreeBuffers() {
  if (memory_ != nullptr) munmap(memory_, buffer_stride_ * buffers_.size());
  if (memfd_ >= 0) close(memfd_);  // client mappings stay valid until munmapped
  memory_ = nullptr;
  memfd_ = -1;
  buffers_.clear();
  queue_order_.clear();
  done_order_.clear();
  owner_fd_ = -1;
}

void FakeV4l2Device::StopStreaming() {
  streaming_ = false;
  for (Buffer& b : buffers_) b.queued = b.done = false;
  queue_order_.clear();
  done_order_.clear();
}

int64_t FakeV4l2Device::FrameIntervalNs() const {
  return static_cast<int64_t>(timeperframe_.numerator) * 1000000000 / timeperframe_.denominator;
}

void FakeV4l2Device::ProduceDueFrames(int64_t now_ns) {
  if (!streaming_) return;
  int64_t interval = FrameIntervalNs();
  // Far behind (the client stalled): skip the frames nobody could have taken.
  if (queue_order_.empty() && now_ns - next_frame_ns_ > interval) {
    int64_t missed = (now_ns - next_frame_ns_) / interval;
    next_frame_number_ += missed;
    next_frame_ns_ += missed * interval;
  }
  while (next_frame_ns_ <= now_ns) {
    if (!queue_order_.empty()) {
      int index = queue_order_.front();
      queue_order_.erase(queue_order_.begin());
      FillBuffer(index, next_frame_number_, next_frame_ns_);
      buffers_[index].queued = false;
      buffers_[index].done = true;
      done_order_.push_back(index);
      ++frames_produced_;
      DriftAutoControls(next_frame_number_);
    }
    ++next_frame_number_;
    next_frame_ns_ += interval;
  }
}

void FakeV4l2Device::DriftAutoControls(uint64_t frame_number) {
  // Auto modes move the manual values, as a real camera's loops do.
  int step = static_cast<int>(frame_number % 50);
  if (controls_.at(V4L2_CID_EXPOSURE_AUTO).value != V4L2_EXPOSURE_MANUAL)
    controls_.at(V4L2_CID_EXPOSURE_ABSOLUTE).value = 100 + step;
  if (controls_.at(V4L2_CID_FOCUS_AUTO).value != 0) controls_.at(V4L2_CID_FOCUS_ABSOLUTE).value = step * 5;
  if (controls_.at(V4L2_CID_AUTO_WHITE_BALANCE).value != 0)
    controls_.at(V4L2_CID_WHITE_BALANCE_TEMPERATURE).value = 4000 + step * 10;
}

void FakeV4l2Device::FillBuffer(int index, uint64_t frame_number, int64_t timestamp_ns) {
  Buffer& b = buffers_[index];
  uint8_t* data = memory_ + static_cast<size_t>(index) * buffer_stride_;
  b.sequence = static_cast<uint32_t>(frame_number);
  b.timestamp_ns = timestamp_ns;
  b.flags = 0;
  uint32_t used = sizeimage_;
  if (fourcc_ == V4L2_PIX_FMT_MJPEG) {
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", Pattern(size_, frame_number), jpeg, {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality});
    if (jpeg.size() > sizeimage_) {
      b.flags = V4L2_BUF_FLAG_ERROR;
      used = 0;
    } else {
      std::memcpy(data, jpeg.data(), jpeg.size());
      used = static_cast<uint32_t>(jpeg.size());
    }
  } else {
    // Rows at the reported stride; a stride or image size too small for the
    // rows (Options::reported_*) leaves the buffer unfilled.
    const cv::Mat wire = WirePixels(fourcc_, size_, frame_number);
    const size_t row_bytes = wire.cols * wire.elemSize();
    const size_t rows = static_cast<size_t>(wire.rows);
    if (bytesperline_ < row_bytes || (rows - 1) * bytesperline_ + row_bytes > sizeimage_) {
      b.flags = V4L2_BUF_FLAG_ERROR;
      used = 0;
    } else {
      for (size_t y = 0; y < rows; ++y) {
        uint8_t* row = data + y * bytesperline_;
        std::memcpy(row, wire.ptr(static_cast<int>(y)), row_bytes);
        const size_t padding = std::min<size_t>(bytesperline_, sizeimage_ - y * bytesperline_) - row_bytes;
        std::memset(row + row_bytes, kPaddingByte, padding);
      }
    }
  }
  if (corrupt_remaining_ > 0 && !(b.flags & V4L2_BUF_FLAG_ERROR)) {
    --corrupt_remaining_;
    if (corrupt_kind_ == FakeCorruption::kTruncated) {
      used /= 2;
    } else {
      std::mt19937 random(static_cast<uint32_t>(frame_number));
      used = std::min<uint32_t>(used, 4096);
      for (uint32_t i = 0; i < used; ++i) data[i] = static_cast<uint8_t>(random());
      if (fourcc_ == V4L2_PIX_FMT_MJPEG) {
        // Framed like a JPEG, so that only decoding can tell.
        data[0] = 0xFF;
        data[1] = 0xD8;
        data[used - 2] = 0xFF;
        data[used - 1] = 0xD9;
      }
    }
  }
  b.bytesused = used;
}

void* FakeV4l2Device::Mmap(void* addr, size_t length, int prot, int flags, off_t offset) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (unplugged_) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  if (buffers_.empty() || offset < 0 || static_cast<size_t>(offset) % buffer_stride_ != 0 ||
      static_cast<size_t>(offset) / buffer_stride_ >= buffers_.size() || length == 0 || length > buffer_stride_) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  void* mapped = mmap(addr, length, prot, flags, memfd_, offset);
  if (mapped != MAP_FAILED) client_mappings_[mapped] = length;
  return mapped;
}

int FakeV4l2Device::Munmap(void* addr, size_t length) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = client_mappings_.find(addr);
  if (it == client_mappings_.end() || it->second != length) return Fail(EINVAL);
  if (munmap(addr, length) != 0) return -1;
  client_mappings_.erase(it);
  return 0;
}

short FakeV4l2Device::Poll(short events, int timeout_ms) {
  std::unique_lock<std::mutex> lock(mutex_);
  int64_t deadline_ns = timeout_ms < 0 ? INT64_MAX : MonotonicNowNs() + int64_t{timeout_ms} * 1000000;
  while (true) {
    if (unplugged_) return POLLERR | POLLHUP;
    // vb2: not streaming, or nothing queued and nothing done, is an error.
    if (!streaming_) return POLLERR;
    int64_t now = MonotonicNowNs();
    ProduceDueFrames(now);
    if (!done_order_.empty()) return static_cast<short>(events & (POLLIN | POLLRDNORM));
    if (queue_order_.empty()) return POLLERR;
    if (now >= deadline_ns) return 0;
    changed_.wait_until(lock, SteadyFromNs(std::min(deadline_ns, next_frame_ns_)));
  }
}

FakeV4l2Syscalls::~FakeV4l2Syscalls() {
  // Handles a client leaked: release them so the devices drop their buffers.
  for (auto& [fd, handle] : handles_) {
    handle.device->CloseHandle(fd);
    close(fd);
  }
}

void FakeV4l2Syscalls::AddDevice(const std::string& path, std::shared_ptr<FakeV4l2Device> device) {
  VS_CHECK(device != nullptr);
  std::lock_guard<std::mutex> lock(mutex_);
  devices_[path] = std::move(device);
}

bool FakeV4l2Syscalls::Lookup(int fd, Handle* handle) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = handles_.find(fd);
  if (it == handles_.end()) return false;
  *handle = it->second;
  return true;
}

int FakeV4l2Syscalls::Open(const char* path, int flags) {
  std::shared_ptr<FakeV4l2Device> device;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = devices_.find(path);
    if (it == devices_.end()) return Fail(ENOENT);
    device = it->second;
  }
  // A real descriptor, only to reserve a number no other file of the process has.
  int fd = memfd_create("fake-v4l2-handle", MFD_CLOEXEC);
  if (fd < 0) return -1;
  if (device->OpenHandle(fd) != 0) {
    int error = errno;
    close(fd);
    return Fail(error);
  }
  std::lock_guard<std::mutex> lock(mutex_);
  handles_[fd] = Handle{device, (flags & O_NONBLOCK) != 0};
  return fd;
}

int FakeV4l2Syscalls::Close(int fd) {
  Handle handle;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = handles_.find(fd);
    if (it == handles_.end()) return Fail(EBADF);
    handle = it->second;
    handles_.erase(it);
  }
  handle.device->CloseHandle(fd);
  return close(fd);
}

int FakeV4l2Syscalls::Ioctl(int fd, unsigned long request, void* arg) {
  Handle handle;
  if (!Lookup(fd, &handle)) return Fail(EBADF);
  return handle.device->Ioctl(fd, handle.nonblocking, request, arg);
}

void* FakeV4l2Syscalls::Mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) {
  Handle handle;
  if (!Lookup(fd, &handle)) {
    errno = EBADF;
    return MAP_FAILED;
  }
  void* mapped = handle.device->Mmap(addr, length, prot, flags, offset);
  if (mapped != MAP_FAILED) {
    std::lock_guard<std::mutex> lock(mutex_);
    mappings_[mapped] = handle.device;
  }
  return mapped;
}

int FakeV4l2Syscalls::Munmap(void* addr, size_t length) {
  std::shared_ptr<FakeV4l2Device> device;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = mappings_.find(addr);
    if (it == mappings_.end()) return Fail(EINVAL);
    device = it->second;
  }
  int result = device->Munmap(addr, length);
  if (result == 0) {
    std::lock_guard<std::mutex> lock(mutex_);
    mappings_.erase(addr);
  }
  return result;
}

int FakeV4l2Syscalls::Poll(pollfd* fds, nfds_t nfds, int timeout_ms) {
  if (nfds == 1) {
    Handle handle;
    if (!Lookup(fds[0].fd, &handle)) {
      fds[0].revents = POLLNVAL;
      return 1;
    }
    fds[0].revents = handle.device->Poll(fds[0].events, timeout_ms);
    return fds[0].revents != 0 ? 1 : 0;
  }
  // Several descriptors: check each without waiting, then sleep a little.
  auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (true) {
    int ready = 0;
    for (nfds_t i = 0; i < nfds; ++i) {
      Handle handle;
      fds[i].revents = Lookup(fds[i].fd, &handle) ? handle.device->Poll(fds[i].events, 0) : POLLNVAL;
      ready += fds[i].revents != 0;
    }
    if (ready > 0 || timeout_ms == 0 || (timeout_ms > 0 && std::chrono::steady_clock::now() >= deadline))
      return ready;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

}  // namespace viewsphere
