#include "capture/v4l2_source.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <optional>
#include <tuple>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/image_header.h"

namespace viewsphere {

namespace {

// "ENODEV (No such device)".
std::string ErrnoText(int error) {
  const char* name = strerrorname_np(error);
  const char* description = strerrordesc_np(error);
  std::string text = name ? name : ("errno " + std::to_string(error));
  if (description) text += std::string(" (") + description + ")";
  return text;
}

std::optional<PixelFormat> FormatFromFourcc(uint32_t fourcc) {
  switch (fourcc) {
    case V4L2_PIX_FMT_MJPEG: case V4L2_PIX_FMT_JPEG: return PixelFormat::kMJPEG;
    case V4L2_PIX_FMT_YUYV: return PixelFormat::kYUYV;
    case V4L2_PIX_FMT_RGB24: return PixelFormat::kRGB8;
    case V4L2_PIX_FMT_BGR24: return PixelFormat::kBGR8;
    case V4L2_PIX_FMT_GREY: return PixelFormat::kGray8;
    default: return std::nullopt;
  }
}

std::string FourccText(uint32_t fourcc) {
  std::string text;
  for (int i = 0; i < 4; ++i) {
    char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c != ' ' && c != '\0') text += (c >= 32 && c < 127) ? c : '?';
  }
  return text;
}

std::string FormatText(uint32_t fourcc) {
  std::optional<PixelFormat> format = FormatFromFourcc(fourcc);
  return format ? PixelFormatName(*format) : FourccText(fourcc);
}

// Bytes per pixel of the uncompressed wire formats (YUYV: 4 bytes per 2 pixels).
uint32_t BytesPerPixel(PixelFormat format) {
  switch (format) {
    case PixelFormat::kYUYV: return 2;
    case PixelFormat::kGray8: return 1;
    case PixelFormat::kRGB8: case PixelFormat::kBGR8: return 3;
    default: return 0;
  }
}

std::string SizeText(int width, int height) { return std::to_string(width) + "x" + std::to_string(height); }

std::string FpsText(double fps) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g fps", std::round(fps * 1000.0) / 1000.0);
  return text;
}

double FpsFromInterval(const v4l2_fract& interval) {
  if (interval.numerator == 0 || interval.denominator == 0) return 0.0;
  return static_cast<double>(interval.denominator) / interval.numerator;
}

v4l2_fract IntervalFromFps(double fps) {
  // Millisecond-of-a-frame precision is plenty; reduce the fraction.
  uint32_t numerator = 1000;
  uint32_t denominator = static_cast<uint32_t>(std::lround(fps * 1000.0));
  uint32_t a = numerator, b = denominator;
  while (b != 0) std::tie(a, b) = std::make_tuple(b, a % b);
  if (a == 0) a = 1;
  return v4l2_fract{numerator / a, denominator / a};
}

int64_t MonotonicNowNs() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<int64_t>(now.tv_sec) * 1000000000 + now.tv_nsec;
}

std::string Join(const std::vector<std::string>& parts, const char* separator) {
  std::string out;
  for (const std::string& part : parts) {
    if (!out.empty()) out += separator;
    out += part;
  }
  return out;
}

// Frame sizes a format offers: a discrete list or a (stepwise) range.
struct SizeOffer {
  std::vector<cv::Size> discrete;
  bool range = false;
  cv::Size min_size, max_size, step{1, 1};
  bool known() const { return range || !discrete.empty(); }
};

// Frame rates offered at one format and size.
struct RateOffer {
  std::vector<v4l2_fract> discrete;
  bool range = false;
  double min_fps = 0.0, max_fps = 0.0;
  bool known() const { return range || !discrete.empty(); }
};

struct OfferedFormat {
  uint32_t fourcc = 0;
  PixelFormat format = PixelFormat::kAny;
  bool emulated = false;
  SizeOffer sizes;
};

SizeOffer QuerySizes(V4l2Syscalls& syscalls, int fd, uint32_t fourcc) {
  SizeOffer offer;
  for (uint32_t index = 0; index < 256; ++index) {
    v4l2_frmsizeenum sizes{};
    sizes.index = index;
    sizes.pixel_format = fourcc;
    if (V4l2IoctlRetry(syscalls, fd, VIDIOC_ENUM_FRAMESIZES, &sizes) != 0) break;
    if (sizes.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
      offer.discrete.emplace_back(sizes.discrete.width, sizes.discrete.height);
      continue;
    }
    offer.range = true;
    offer.min_size = cv::Size(sizes.stepwise.min_width, sizes.stepwise.min_height);
    offer.max_size = cv::Size(sizes.stepwise.max_width, sizes.stepwise.max_height);
    offer.step = sizes.type == V4L2_FRMSIZE_TYPE_STEPWISE
                     ? cv::Size(std::max<int>(1, sizes.stepwise.step_width), std::max<int>(1, sizes.stepwise.step_height))
                     : cv::Size(1, 1);
    break;
  }
  return offer;
}

RateOffer QueryRates(V4l2Syscalls& syscalls, int fd, uint32_t fourcc, cv::Size size) {
  RateOffer offer;
  for (uint32_t index = 0; index < 256; ++index) {
    v4l2_frmivalenum intervals{};
    intervals.index = index;
    intervals.pixel_format = fourcc;
    intervals.width = size.width;
    intervals.height = size.height;
    if (V4l2IoctlRetry(syscalls, fd, VIDIOC_ENUM_FRAMEINTERVALS, &intervals) != 0) break;
    if (intervals.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
      if (intervals.discrete.numerator != 0 && intervals.discrete.denominator != 0)
        offer.discrete.push_back(intervals.discrete);
      continue;
    }
    offer.range = true;
    offer.max_fps = FpsFromInterval(intervals.stepwise.min);
    offer.min_fps = FpsFromInterval(intervals.stepwise.max);
    break;
  }
  return offer;
}

int SizeDistance(cv::Size a, cv::Size b) { return std::abs(a.width - b.width) + std::abs(a.height - b.height); }

// The offered size nearest to `wanted`; `wanted` itself when the driver does
// not enumerate sizes (TRY_FMT then decides).
cv::Size NearestSize(const SizeOffer& offer, cv::Size wanted) {
  if (offer.range) {
    auto snap = [](int v, int lo, int hi, int step) {
      v = std::clamp(v, lo, hi);
      return std::min(hi, lo + (v - lo + step / 2) / step * step);
    };
    return cv::Size(snap(wanted.width, offer.min_size.width, offer.max_size.width, offer.step.width),
                    snap(wanted.height, offer.min_size.height, offer.max_size.height, offer.step.height));
  }
  if (offer.discrete.empty()) return wanted;
  cv::Size best = offer.discrete.front();
  for (const cv::Size& size : offer.discrete)
    if (SizeDistance(size, wanted) < SizeDistance(best, wanted)) best = size;
  return best;
}

cv::Size LargestSize(const SizeOffer& offer) {
  if (offer.range) return offer.max_size;
  cv::Size best(0, 0);
  for (const cv::Size& size : offer.discrete)
    if (size.area() > best.area()) best = size;
  return best;
}

// The offered interval nearest to `fps` (ties: the faster one).
v4l2_fract NearestInterval(const RateOffer& offer, double fps) {
  if (offer.range) return IntervalFromFps(std::clamp(fps, offer.min_fps, offer.max_fps));
  if (offer.discrete.empty()) return IntervalFromFps(fps);
  v4l2_fract best = offer.discrete.front();
  for (const v4l2_fract& interval : offer.discrete) {
    double d = std::abs(FpsFromInterval(interval) - fps), best_d = std::abs(FpsFromInterval(best) - fps);
    if (d < best_d || (d == best_d && FpsFromInterval(interval) > FpsFromInterval(best))) best = interval;
  }
  return best;
}

bool RatesClose(double a, double b) { return std::abs(a - b) <= 0.005 * std::max(a, b); }

bool OffersRate(const RateOffer& offer, double fps) {
  if (!offer.known()) return true;  // unknown: S_PARM decides
  return RatesClose(FpsFromInterval(NearestInterval(offer, fps)), fps);
}

enum class ControlKind { kScaled, kBoolean, kExposureMenu };
struct ControlMapping {
  ControlId id;
  uint32_t cid;
  ControlKind kind;
  double scale;                // viewsphere units per V4L2 unit
  ControlId automatic;         // the auto mode that owns a manual control (or itself)
};
constexpr ControlMapping kControlMappings[] = {
    {ControlId::kExposureUs, V4L2_CID_EXPOSURE_ABSOLUTE, ControlKind::kScaled, 100.0, ControlId::kAutoExposure},
    {ControlId::kAutoExposure, V4L2_CID_EXPOSURE_AUTO, ControlKind::kExposureMenu, 1.0, ControlId::kAutoExposure},
    {ControlId::kGainDb, V4L2_CID_GAIN, ControlKind::kScaled, 1.0, ControlId::kGainDb},
    {ControlId::kFocus, V4L2_CID_FOCUS_ABSOLUTE, ControlKind::kScaled, 1.0, ControlId::kAutoFocus},
    {ControlId::kAutoFocus, V4L2_CID_FOCUS_AUTO, ControlKind::kBoolean, 1.0, ControlId::kAutoFocus},
    {ControlId::kWhiteBalanceK, V4L2_CID_WHITE_BALANCE_TEMPERATURE, ControlKind::kScaled, 1.0,
     ControlId::kAutoWhiteBalance},
    {ControlId::kAutoWhiteBalance, V4L2_CID_AUTO_WHITE_BALANCE, ControlKind::kBoolean, 1.0,
     ControlId::kAutoWhiteBalance},
};

const ControlMapping* FindMapping(ControlId id) {
  for (const ControlMapping& mapping : kControlMappings)
    if (mapping.id == id) return &mapping;
  return nullptr;
}

std::optional<double> AsNumber(const ControlValue& value) {
  if (const double* d = std::get_if<double>(&value)) return *d;
  if (const int64_t* i = std::get_if<int64_t>(&value)) return static_cast<double>(*i);
  return std::nullopt;
}

std::optional<bool> AsBool(const ControlValue& value) {
  if (const bool* b = std::get_if<bool>(&value)) return *b;
  if (const int64_t* i = std::get_if<int64_t>(&value)) {
    if (*i == 0 || *i == 1) return *i == 1;
  }
  return std::nullopt;
}

std::string NumberText(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", v);
  return text;
}

}  // namespace

std::vector<PixelFormat> V4l2FormatPreference(int width, int height) {
  if (static_cast<int64_t>(width) * height > 640 * 480)
    return {PixelFormat::kMJPEG, PixelFormat::kYUYV, PixelFormat::kRGB8, PixelFormat::kBGR8, PixelFormat::kGray8};
  return {PixelFormat::kRGB8, PixelFormat::kBGR8, PixelFormat::kYUYV, PixelFormat::kMJPEG, PixelFormat::kGray8};
}

Status V4l2Source::Options::Check() const {
  if (device_path.empty())
    return Status(StatusCode::kInvalidArgument, "v4l2: needs a device node, e.g. v4l2:/dev/video0");
  if (poll_timeout_ms < 1 || poll_timeout_ms > 10000)
    return Status(StatusCode::kInvalidArgument, "v4l2 poll_timeout_ms must be in [1, 10000]");
  if (max_consecutive_failures < 1)
    return Status(StatusCode::kInvalidArgument, "v4l2 max_consecutive_failures must be >= 1");
  return Status::Ok();
}

V4l2Source::V4l2Source(Options options)
    : options_(std::move(options)), syscalls_(options_.syscalls ? options_.syscalls : LibV4l2Syscalls()) {
  Status check = options_.Check();
  VS_CHECK_MSG(check.ok(), check.message());
}

V4l2Source::~V4l2Source() {
  (void)StopStreaming();
  if (fd_ >= 0) syscalls_->Close(fd_);
}

std::string V4l2Source::DeviceName() const {
  return card_.empty() ? options_.device_path : options_.device_path + " (" + card_ + ")";
}

Status V4l2Source::ErrnoStatus(const char* call, int error) const {
  std::string what = std::string(call) + " on " + DeviceName() + " failed: " + ErrnoText(error);
  switch (error) {
    case ENODEV: case ENXIO:
      return Status(StatusCode::kDeviceLost, what + "; the camera was disconnected: reconnect the camera and resume the session");
    case EBUSY:
      return Status(StatusCode::kBusy, what + "; another program is using the camera: close it (find it with `fuser " +
                                           options_.device_path + "`) and try again");
    case ENOSPC:
      return Status(StatusCode::kUnsupported,
                    what + "; not enough USB bandwidth: choose a smaller size, a lower frame rate or MJPEG, or "
                           "plug the camera into another USB port");
    case EINVAL: case ENOTTY:
      return Status(StatusCode::kUnsupported, what + "; the device does not support this");
    default:
      return Status(StatusCode::kIoError, what + "; check the cable and `dmesg`, then reconnect the camera");
  }
}

SourceInfo V4l2Source::Info() const {
  SourceInfo info;
  info.uri = "v4l2:" + options_.device_path;
  info.backend = "v4l2";
  info.model = card_;
  return info;
}

SourceStats V4l2Source::Stats() const {
  SourceStats stats;
  stats.delivered = delivered_.load();
  stats.dropped = dropped_.load();
  stats.errors = errors_.load();
  return stats;
}

Status V4l2Source::DoOpen() {
  const std::string& path = options_.device_path;
  int fd = syscalls_->Open(path.c_str(), O_RDWR | O_NONBLOCK);
  if (fd < 0) {
    int error = errno;
    if (error == ENOENT || error == ENODEV || error == ENXIO)
      return Status(StatusCode::kNotFound, "no video device " + path +
                                               ": plug the camera in, check `ls /dev/video*`, or list cameras with "
                                               "`viewsphere cameras`");
    if (error == EBUSY)
      return Status(StatusCode::kBusy, path + " is busy: another program is using the camera; close it (find it "
                                              "with `fuser " + path + "`) and try again");
    if (error == ENOTTY || error == EINVAL)  // libv4l2's VIDIOC_QUERYCAP inside v4l2_open failed
      return Status(StatusCode::kUnsupported, path + " is not a V4L2 video device (" + ErrnoText(error) +
                                                  "); list cameras with `viewsphere cameras`");
    if (error == EACCES || error == EPERM)
      return Status(StatusCode::kIoError, "permission denied opening " + path +
                                              ": add your user to the 'video' group (sudo usermod -aG video $USER) "
                                              "and log in again");
    return Status(StatusCode::kIoError, "cannot open " + path + ": " + ErrnoText(error));
  }
  v4l2_capability cap{};
  if (V4l2IoctlRetry(*syscalls_, fd, VIDIOC_QUERYCAP, &cap) != 0) {
    int error = errno;
    syscalls_->Close(fd);
    return Status(StatusCode::kUnsupported, path + " is not a V4L2 device (VIDIOC_QUERYCAP: " + ErrnoText(error) +
                                                "); list cameras with `viewsphere cameras`");
  }
  uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  std::string card(reinterpret_cast<const char*>(cap.card), strnlen(reinterpret_cast<const char*>(cap.card), sizeof(cap.card)));
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    syscalls_->Close(fd);
    if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE)
      return Status(StatusCode::kUnsupported, path + " (" + card + ") only offers multi-planar capture, which the "
                                                                   "v4l2 backend does not support; try libcamera:");
    return Status(StatusCode::kUnsupported,
                  path + " (" + card + ") is not a video capture device (UVC cameras also create a metadata node); "
                                       "use the camera's other /dev/video* node, listed by `viewsphere cameras`");
  }
  if (!(caps & V4L2_CAP_STREAMING)) {
    syscalls_->Close(fd);
    return Status(StatusCode::kUnsupported,
                  path + " (" + card + ") does not support streaming I/O, which the v4l2 backend needs");
  }
  fd_ = fd;
  card_ = card;
  QueryControls();
  wire_ = WireFormat();
  return Status::Ok();
}

void V4l2Source::QueryControls() {
  controls_.clear();
  exposure_auto_on_ = -1;
  exposure_manual_ok_ = false;
  for (const ControlMapping& mapping : kControlMappings) {
    v4l2_queryctrl query{};
    query.id = mapping.cid;
    if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_QUERYCTRL, &query) != 0) continue;
    if (query.flags & V4L2_CTRL_FLAG_DISABLED) continue;
    controls_.push_back(DeviceControl{mapping.id, query});
    if (mapping.kind != ControlKind::kExposureMenu) continue;
    auto has_item = [&](int32_t index) {
      if (query.type != V4L2_CTRL_TYPE_MENU) return index >= query.minimum && index <= query.maximum;
      v4l2_querymenu menu{};
      menu.id = mapping.cid;
      menu.index = static_cast<uint32_t>(index);
      return index >= query.minimum && index <= query.maximum &&
             V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_QUERYMENU, &menu) == 0;
    };
    // UVC webcams offer aperture priority (auto exposure, fixed iris) rather than full auto.
    if (has_item(V4L2_EXPOSURE_APERTURE_PRIORITY)) exposure_auto_on_ = V4L2_EXPOSURE_APERTURE_PRIORITY;
    else if (has_item(V4L2_EXPOSURE_AUTO)) exposure_auto_on_ = V4L2_EXPOSURE_AUTO;
    exposure_manual_ok_ = has_item(V4L2_EXPOSURE_MANUAL);
  }
}

const V4l2Source::DeviceControl* V4l2Source::FindControl(ControlId id) const {
  for (const DeviceControl& control : controls_)
    if (control.id == id) return &control;
  return nullptr;
}

ConfigStatus V4l2Source::DoConfigure(StreamConfig* config, std::string* message) {
  std::vector<std::string> notes;
  auto invalid = [&](const Status& status) {
    *message = status.message();
    return ConfigStatus::kInvalid;
  };

  // Formats the device offers, and which of them we can decode.
  std::vector<OfferedFormat> offered;
  std::vector<std::string> undecodable;
  for (uint32_t index = 0; index < 256; ++index) {
    v4l2_fmtdesc desc{};
    desc.index = index;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_ENUM_FMT, &desc) != 0) {
      if (errno == ENODEV) return invalid(ErrnoStatus("VIDIOC_ENUM_FMT", ENODEV));
      break;
    }
    std::optional<PixelFormat> format = FormatFromFourcc(desc.pixelformat);
    if (!format) {
      undecodable.push_back(FourccText(desc.pixelformat));
      continue;
    }
    OfferedFormat entry;
    entry.fourcc = desc.pixelformat;
    entry.format = *format;
    entry.emulated = (desc.flags & V4L2_FMT_FLAG_EMULATED) != 0;
    entry.sizes = QuerySizes(*syscalls_, fd_, desc.pixelformat);
    offered.push_back(entry);
  }
  if (offered.empty())
    return invalid(Status(StatusCode::kUnsupported,
                          DeviceName() + " offers " + (undecodable.empty() ? "no formats" : Join(undecodable, ", ")) +
                              ", none of which viewsphere decodes (MJPEG, YUYV, RGB24, BGR24, GREY); use another "
                              "camera or backend"));

  // The size to aim for: the request, or the driver's current size.
  v4l2_format current{};
  current.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_FMT, &current) != 0)
    return invalid(ErrnoStatus("VIDIOC_G_FMT", errno));
  const bool size_requested = config->width > 0 && config->height > 0;
  cv::Size wanted(config->width > 0 ? config->width : static_cast<int>(current.fmt.pix.width),
                  config->height > 0 ? config->height : static_cast<int>(current.fmt.pix.height));

  // Pick the format.
  const OfferedFormat* chosen = nullptr;
  if (config->pixel_format != PixelFormat::kAny) {
    for (const OfferedFormat& entry : offered)
      if (entry.format == config->pixel_format && (chosen == nullptr || (chosen->emulated && !entry.emulated)))
        chosen = &entry;
  }
  if (chosen == nullptr) {
    std::vector<PixelFormat> preference = V4l2FormatPreference(wanted.width, wanted.height);
    auto rank = [&preference](const OfferedFormat& entry) {
      int position = static_cast<int>(std::find(preference.begin(), preference.end(), entry.format) - preference.begin());
      return (entry.emulated ? 100 : 0) + position;
    };
    std::tuple<int, int, int> best_key{INT32_MAX, INT32_MAX, INT32_MAX};
    for (const OfferedFormat& entry : offered) {
      cv::Size size = NearestSize(entry.sizes, wanted);
      bool rate_missing = config->frame_rate > 0.0 &&
                          !OffersRate(QueryRates(*syscalls_, fd_, entry.fourcc, size), config->frame_rate);
      std::tuple<int, int, int> key{SizeDistance(size, wanted), rate_missing ? 1 : 0, rank(entry)};
      if (key < best_key) {
        best_key = key;
        chosen = &entry;
      }
    }
    if (config->pixel_format != PixelFormat::kAny) {
      std::vector<std::string> names;
      for (const OfferedFormat& entry : offered) names.push_back(PixelFormatName(entry.format));
      notes.push_back(std::string("pixel format ") + PixelFormatName(config->pixel_format) + " is not offered by " +
                      DeviceName() + " (it offers " + Join(names, ", ") + "); using " +
                      PixelFormatName(chosen->format));
    }
  }

  cv::Size size = NearestSize(chosen->sizes, wanted);
  if (size_requested && size != wanted)
    notes.push_back("size " + SizeText(wanted.width, wanted.height) + " is not offered for " +
                    PixelFormatName(chosen->format) + "; using the nearest, " + SizeText(size.width, size.height));

  // Apply it; the driver has the last word.
  v4l2_format format{};
  format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  format.fmt.pix.width = size.width;
  format.fmt.pix.height = size.height;
  format.fmt.pix.pixelformat = chosen->fourcc;
  format.fmt.pix.field = V4L2_FIELD_NONE;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_S_FMT, &format) != 0) {
    int error = errno;
    if (error == EBUSY)
      return invalid(Status(StatusCode::kBusy, DeviceName() + " is in use by another program (VIDIOC_S_FMT: " +
                                                   ErrnoText(error) + "); close it (find it with `fuser " +
                                                   options_.device_path + "`) and configure again"));
    return invalid(ErrnoStatus("VIDIOC_S_FMT", error));
  }
  std::optional<PixelFormat> accepted = FormatFromFourcc(format.fmt.pix.pixelformat);
  if (!accepted)
    return invalid(Status(StatusCode::kUnsupported, DeviceName() + " switched to " +
                                                        FourccText(format.fmt.pix.pixelformat) +
                                                        ", which viewsphere does not decode; request MJPEG or YUYV"));
  cv::Size accepted_size(format.fmt.pix.width, format.fmt.pix.height);
  if (format.fmt.pix.pixelformat != chosen->fourcc)
    notes.push_back(std::string("the driver chose ") + PixelFormatName(*accepted) + " instead of " +
                    PixelFormatName(chosen->format));
  if (accepted_size != size && size_requested)
    notes.push_back("the driver set " + SizeText(accepted_size.width, accepted_size.height) + " instead of " +
                    SizeText(size.width, size.height));
  if (accepted_size.width <= 0 || accepted_size.height <= 0)
    return invalid(Status(StatusCode::kUnsupported, DeviceName() + " reported an empty frame size"));

  StatusOr<WireFormat> wire = CheckWireFormat(format.fmt.pix, *accepted);
  if (!wire.ok()) return invalid(wire.status());
  wire_ = *wire;

  // Frame rate.
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  bool have_parm = V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_PARM, &parm) == 0;
  bool settable = have_parm && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME);
  double rate = have_parm ? FpsFromInterval(parm.parm.capture.timeperframe) : 0.0;
  if (config->frame_rate > 0.0) {
    if (!settable) {
      notes.push_back(DeviceName() + " cannot set its frame rate; it runs at " +
                      (rate > 0.0 ? FpsText(rate) : std::string("its own rate")));
    } else {
      RateOffer rates = QueryRates(*syscalls_, fd_, wire_.fourcc, accepted_size);
      v4l2_streamparm set{};
      set.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      set.parm.capture.timeperframe = NearestInterval(rates, config->frame_rate);
      if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_S_PARM, &set) != 0) {
        int error = errno;
        if (error == EBUSY)
          return invalid(Status(StatusCode::kBusy, DeviceName() + " is in use by another program (VIDIOC_S_PARM: " +
                                                       ErrnoText(error) + "); close it and configure again"));
        return invalid(ErrnoStatus("VIDIOC_S_PARM", error));
      }
      rate = FpsFromInterval(set.parm.capture.timeperframe);
      if (!RatesClose(rate, config->frame_rate))
        notes.push_back("frame rate " + FpsText(config->frame_rate) + " is not offered at " +
                        SizeText(accepted_size.width, accepted_size.height) + " " + PixelFormatName(*accepted) +
                        "; using " + FpsText(rate));
    }
  }

  if (config->offset_x != 0 || config->offset_y != 0) {
    notes.push_back("the v4l2 backend does not crop; the ROI offset is ignored and the full frame captured");
    config->offset_x = 0;
    config->offset_y = 0;
  }
  config->width = accepted_size.width;
  config->height = accepted_size.height;
  config->pixel_format = *accepted;
  config->frame_rate = rate;
  *message = Join(notes, "; ");
  return notes.empty() ? ConfigStatus::kValid : ConfigStatus::kAdjusted;
}

StatusOr<V4l2Source::WireFormat> V4l2Source::CheckWireFormat(const v4l2_pix_format& pix, PixelFormat format) const {
  WireFormat wire;
  wire.fourcc = pix.pixelformat;
  wire.format = format;
  wire.width = static_cast<int>(pix.width);
  wire.height = static_cast<int>(pix.height);
  wire.bytesperline = pix.bytesperline;
  wire.sizeimage = pix.sizeimage;
  if (format == PixelFormat::kMJPEG) return wire;  // compressed: no rows; bytesused decides
  // Raw rows: the driver's stride (bytesperline, which may include padding
  // after each row) must hold a row, and sizeimage every row at that stride;
  // otherwise rows would overlap or run past the buffer. 0 means the driver
  // left the field unset: packed rows, and sizeimage from them.
  const uint32_t bytes_per_pixel = BytesPerPixel(format);
  const uint64_t row_bytes = static_cast<uint64_t>(pix.width) * bytes_per_pixel;
  const std::string what = DeviceName() + " reports " + SizeText(wire.width, wire.height) + " " +
                           FormatText(pix.pixelformat) + " with ";
  const std::string advice = "; its driver is broken: choose another pixel format (e.g. MJPEG) or update the driver";
  if (wire.bytesperline == 0) wire.bytesperline = static_cast<uint32_t>(row_bytes);
  if (wire.bytesperline < row_bytes)
    return Status(StatusCode::kUnsupported,
                  what + "bytesperline " + std::to_string(wire.bytesperline) + ", less than the " +
                      std::to_string(row_bytes) + " bytes (" + std::to_string(pix.width) + " pixels x " +
                      std::to_string(bytes_per_pixel) + (bytes_per_pixel == 1 ? " byte" : " bytes") +
                      ") one row needs" + advice);
  const uint64_t image_bytes = static_cast<uint64_t>(wire.bytesperline) * pix.height;
  if (wire.sizeimage == 0 && image_bytes <= UINT32_MAX) wire.sizeimage = static_cast<uint32_t>(image_bytes);
  if (wire.sizeimage < image_bytes)
    return Status(StatusCode::kUnsupported,
                  what + "sizeimage " + std::to_string(wire.sizeimage) + ", less than the " +
                      std::to_string(image_bytes) + " bytes (bytesperline " + std::to_string(wire.bytesperline) +
                      " x " + std::to_string(pix.height) + " rows) a frame needs" + advice);
  return wire;
}

Status V4l2Source::DoStart() {
  const StreamConfig& stream = config();
  v4l2_requestbuffers request{};
  request.count = static_cast<uint32_t>(std::max(2, stream.buffer_count));
  request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  request.memory = V4L2_MEMORY_MMAP;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_REQBUFS, &request) != 0) {
    int error = errno;
    if (error == EINVAL)
      return Status(StatusCode::kUnsupported, DeviceName() + " does not support memory-mapped streaming");
    return ErrnoStatus("VIDIOC_REQBUFS", error);
  }
  buffers_requested_ = true;
  if (request.count == 0) {
    (void)StopStreaming();
    return Status(StatusCode::kIoError, DeviceName() + " allocated no capture buffers; reconnect the camera");
  }
  for (uint32_t index = 0; index < request.count; ++index) {
    v4l2_buffer buffer{};
    buffer.index = index;
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_QUERYBUF, &buffer) != 0) {
      Status status = ErrnoStatus("VIDIOC_QUERYBUF", errno);
      (void)StopStreaming();
      return status;
    }
    // A buffer that cannot hold the rows Configure() accepted would make every
    // frame a "short raw frame": refuse it now, naming the numbers.
    const size_t frame_bytes = wire_.format == PixelFormat::kMJPEG
                                   ? 0
                                   : static_cast<size_t>(wire_.bytesperline) * (wire_.height - 1) +
                                         static_cast<size_t>(wire_.width) * BytesPerPixel(wire_.format);
    if (buffer.length < frame_bytes) {
      (void)StopStreaming();
      return Status(StatusCode::kUnsupported,
                    DeviceName() + " allocated capture buffer " + std::to_string(index) + " of " +
                        std::to_string(buffer.length) + " bytes, less than the " + std::to_string(frame_bytes) +
                        " bytes a " + SizeText(wire_.width, wire_.height) + " " + FormatText(wire_.fourcc) +
                        " frame at bytesperline " + std::to_string(wire_.bytesperline) +
                        " needs; its driver is broken: choose another pixel format (e.g. MJPEG) or update the "
                        "driver");
    }
    void* data = syscalls_->Mmap(nullptr, buffer.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buffer.m.offset);
    if (data == MAP_FAILED) {
      Status status = ErrnoStatus("mmap", errno);
      (void)StopStreaming();
      return status;
    }
    buffers_.push_back(MappedBuffer{data, buffer.length});
  }
  for (uint32_t index = 0; index < request.count; ++index) {
    v4l2_buffer buffer{};
    buffer.index = index;
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_QBUF, &buffer) != 0) {
      Status status = ErrnoStatus("VIDIOC_QBUF", errno);
      (void)StopStreaming();
      return status;
    }
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_STREAMON, &type) != 0) {
    Status status = ErrnoStatus("VIDIOC_STREAMON", errno);
    (void)StopStreaming();
    return status;
  }
  stream_on_ = true;
  pool_ = BufferPool::Create(stream.buffer_count);
  queue_ = std::make_unique<FrameQueue>(static_cast<size_t>(stream.buffer_count));
  have_sequence_ = false;
  sequence_ = 0;
  stop_requested_ = false;
  capture_thread_ = std::thread(&V4l2Source::CaptureLoop, this);
  return Status::Ok();
}

void V4l2Source::FailStream(const std::string& call, int error) {
  if (error == ENODEV || error == ENXIO)
    queue_->Fail(Status(StatusCode::kDeviceLost, "camera " + DeviceName() + " was disconnected while streaming (" +
                                                     call + ": " + ErrnoText(error) +
                                                     "); reconnect the camera and resume the session"));
  else
    queue_->Fail(Status(StatusCode::kDeviceLost, "camera " + DeviceName() + " stopped delivering frames (" + call +
                                                     ": " + ErrnoText(error) +
                                                     "); reconnect the camera and resume the session"));
}

void V4l2Source::CaptureLoop() {
  int consecutive_failures = 0;
  while (!stop_requested_) {
    pollfd poll_fd{fd_, POLLIN, 0};
    int ready = syscalls_->Poll(&poll_fd, 1, options_.poll_timeout_ms);
    if (ready < 0) {
      if (errno == EINTR) continue;
      FailStream("poll", errno);
      return;
    }
    if (ready == 0) continue;
    const bool poll_error = (poll_fd.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0;
    v4l2_buffer buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_DQBUF, &buffer) != 0) {
      int error = errno;
      if (error == EAGAIN && !poll_error) continue;
      // A poll error with nothing to dequeue means the stream is gone.
      if (error == EAGAIN) error = ENODEV;
      if (error != ENODEV && error != ENXIO && ++consecutive_failures < options_.max_consecutive_failures) {
        ++errors_;
        continue;
      }
      FailStream("VIDIOC_DQBUF", error);
      return;
    }
    consecutive_failures = 0;
    if (buffer.index < buffers_.size()) {
      DeliverBuffer(buffer);
    } else {
      ++errors_;
    }
    if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_QBUF, &buffer) != 0) {
      FailStream("VIDIOC_QBUF", errno);
      return;
    }
  }
}

void V4l2Source::DeliverBuffer(const v4l2_buffer& buffer) {
  // Sequence numbers from 0 at Start(); gaps are frames the driver dropped
  // because every buffer was dequeued.
  if (!have_sequence_) {
    have_sequence_ = true;
    sequence_ = 0;
  } else {
    uint32_t delta = buffer.sequence - last_driver_sequence_;
    if (delta == 0) delta = 1;  // a driver that does not count frames
    if (delta > 1) dropped_ += delta - 1;
    sequence_ += delta;
  }
  last_driver_sequence_ = buffer.sequence;

  if (buffer.flags & V4L2_BUF_FLAG_ERROR) {
    ++errors_;
    return;
  }
  cv::Mat image;
  std::shared_ptr<void> lease;
  int type = wire_.format == PixelFormat::kGray8 ? CV_8UC1 : CV_8UC3;
  if (!pool_->Acquire(wire_.height, wire_.width, type, &image, &lease)) {
    ++dropped_;
    return;
  }
  const MappedBuffer& mapped = buffers_[buffer.index];
  size_t bytesused = std::min<size_t>(buffer.bytesused, mapped.length);
  if (!ConvertBuffer(static_cast<const uint8_t*>(mapped.data), bytesused, &image).ok()) {
    ++errors_;
    return;
  }
  Frame frame;
  frame.image = std::move(image);
  frame.lease = std::move(lease);
  frame.sequence = sequence_;
  int64_t timestamp = static_cast<int64_t>(buffer.timestamp.tv_sec) * 1000000000 +
                      static_cast<int64_t>(buffer.timestamp.tv_usec) * 1000;
  frame.timestamp_ns = timestamp != 0 ? timestamp : MonotonicNowNs();
  frame.source_format = wire_.format;
  frame.copies = 1;  // the conversion from the driver's buffer into the pool
  frame.metadata["v4l2_sequence"] = std::to_string(buffer.sequence);
  frame.metadata["v4l2_bytesused"] = std::to_string(buffer.bytesused);
  if (!queue_->Push(std::move(frame))) ++dropped_;
}

Status V4l2Source::ConvertBuffer(const uint8_t* data, size_t bytesused, cv::Mat* out) const {
  const int width = wire_.width, height = wire_.height;
  if (wire_.format == PixelFormat::kMJPEG) {
    // OpenCV 4.6's imdecode into a given Mat leaves it untouched (and returns
    // it) when it cannot read the header, so the walk is what tells a damaged
    // frame from a good one. A frame cut short on the bus decodes
    // "successfully" into grey rows, so the walk must reach the end-of-image
    // marker through the scan data; cameras may pad after it, and only
    // [0, end_offset) is decoded.
    const JpegWalk walk = WalkJpeg(data, bytesused, JpegWalkEnd::kEndOfImage);
    if (!walk.header.has_sos) return Status(StatusCode::kCorrupt, "MJPEG frame with a damaged header");
    if (walk.defect == JpegDefect::kTruncated)  // an ok() walk to kEndOfImage has reached EOI
      return Status(StatusCode::kCorrupt, "MJPEG frame without end-of-image marker");
    if (!walk.ok()) return Status(StatusCode::kCorrupt, "MJPEG frame with damaged scan data (" + walk.message + ")");
    const size_t end = walk.header.end_offset;
    const cv::Size size(walk.header.width, walk.header.height);
    // A size other than the negotiated one would make imdecode allocate.
    if (size != cv::Size(width, height)) return Status(StatusCode::kCorrupt, "MJPEG frame of an unexpected size");
    cv::Mat encoded(1, static_cast<int>(end), CV_8UC1, const_cast<uint8_t*>(data));
    const uint8_t* target = out->data;
    cv::Mat decoded = cv::imdecode(encoded, cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION, out);
    // A failure past the header releases `out`.
    if (decoded.empty() || decoded.data != target) return Status(StatusCode::kCorrupt, "undecodable MJPEG frame");
    return Status::Ok();
  }
  // Rows are read at the driver's stride (Configure() checked that it holds
  // a row); the last row needs no padding after it.
  if (bytesused < static_cast<size_t>(wire_.bytesperline) * (height - 1) +
                      static_cast<size_t>(width) * BytesPerPixel(wire_.format))
    return Status(StatusCode::kCorrupt, "short raw frame");
  uint8_t* pixels = const_cast<uint8_t*>(data);
  switch (wire_.format) {
    case PixelFormat::kYUYV:
      cv::cvtColor(cv::Mat(height, width, CV_8UC2, pixels, wire_.bytesperline), *out, cv::COLOR_YUV2BGR_YUYV);
      break;
    case PixelFormat::kRGB8:
      cv::cvtColor(cv::Mat(height, width, CV_8UC3, pixels, wire_.bytesperline), *out, cv::COLOR_RGB2BGR);
      break;
    case PixelFormat::kBGR8:
      cv::Mat(height, width, CV_8UC3, pixels, wire_.bytesperline).copyTo(*out);
      break;
    case PixelFormat::kGray8:
      cv::Mat(height, width, CV_8UC1, pixels, wire_.bytesperline).copyTo(*out);
      break;
    default: VS_CHECK_MSG(false, "unreachable wire format");
  }
  return Status::Ok();
}

Status V4l2Source::DoNext(Frame* frame, std::chrono::milliseconds timeout) {
  Status status = queue_->Pop(frame, timeout);
  if (status.ok()) ++delivered_;
  return status;
}

Status V4l2Source::StopStreaming() {
  if (capture_thread_.joinable()) {
    stop_requested_ = true;
    capture_thread_.join();
  }
  Status status;
  if (stream_on_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_STREAMOFF, &type) != 0 && errno != ENODEV && errno != ENXIO)
      status = ErrnoStatus("VIDIOC_STREAMOFF", errno);
    stream_on_ = false;
  }
  for (const MappedBuffer& mapped : buffers_) syscalls_->Munmap(mapped.data, mapped.length);
  buffers_.clear();
  if (buffers_requested_) {
    // Frees the driver's buffers; fails harmlessly after an unplug.
    v4l2_requestbuffers request{};
    request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    request.memory = V4L2_MEMORY_MMAP;
    (void)V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_REQBUFS, &request);
    buffers_requested_ = false;
  }
  return status;
}

Status V4l2Source::DoStop() { return StopStreaming(); }

void V4l2Source::DoClose() {
  (void)StopStreaming();
  if (fd_ >= 0) syscalls_->Close(fd_);
  fd_ = -1;
  controls_.clear();
  wire_ = WireFormat();
}

StatusOr<double> V4l2Source::CurrentFrameRate() const {
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_PARM, &parm) != 0) return ErrnoStatus("VIDIOC_G_PARM", errno);
  double fps = FpsFromInterval(parm.parm.capture.timeperframe);
  if (fps <= 0.0) return Status(StatusCode::kUnsupported, DeviceName() + " does not report its frame rate");
  return fps;
}

Status V4l2Source::SetFrameRate(double fps) {
  if (!(fps > 0.0)) return Status(StatusCode::kInvalidArgument, "frame_rate must be > 0");
  StatusOr<double> current = CurrentFrameRate();
  if (current.ok() && RatesClose(*current, fps)) return Status::Ok();
  v4l2_format format{};
  format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_FMT, &format) != 0) return ErrnoStatus("VIDIOC_G_FMT", errno);
  RateOffer rates = QueryRates(*syscalls_, fd_, format.fmt.pix.pixelformat,
                               cv::Size(format.fmt.pix.width, format.fmt.pix.height));
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  parm.parm.capture.timeperframe = NearestInterval(rates, fps);
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_S_PARM, &parm) != 0) {
    int error = errno;
    if (error == EBUSY)
      return Status(StatusCode::kBusy, DeviceName() + " cannot change its frame rate while streaming; Stop(), "
                                                      "Configure() with the new frame_rate and Start() again");
    return ErrnoStatus("VIDIOC_S_PARM", error);
  }
  return Status::Ok();
}

StatusOr<ControlValue> V4l2Source::GetControl(ControlId id) const {
  if (fd_ < 0)
    return Status(StatusCode::kFailedPrecondition, std::string("control ") + ControlName(id) + " of " +
                                                       options_.device_path + " needs the source opened first");
  switch (id) {
    case ControlId::kFrameRate: {
      StatusOr<double> fps = CurrentFrameRate();
      if (!fps.ok()) return fps.status();
      return ControlValue(*fps);
    }
    case ControlId::kPixelFormat:
    case ControlId::kWidth:
    case ControlId::kHeight: {
      v4l2_format format{};
      format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_FMT, &format) != 0) return ErrnoStatus("VIDIOC_G_FMT", errno);
      if (id == ControlId::kWidth) return ControlValue(static_cast<int64_t>(format.fmt.pix.width));
      if (id == ControlId::kHeight) return ControlValue(static_cast<int64_t>(format.fmt.pix.height));
      return ControlValue(FormatText(format.fmt.pix.pixelformat));
    }
    default: break;
  }
  const ControlMapping* mapping = FindMapping(id);
  const DeviceControl* control = FindControl(id);
  if (mapping == nullptr || control == nullptr) return FrameSource::GetControl(id);
  v4l2_control value{};
  value.id = mapping->cid;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_CTRL, &value) != 0)
    return ErrnoStatus((std::string("VIDIOC_G_CTRL ") + ControlName(id)).c_str(), errno);
  switch (mapping->kind) {
    case ControlKind::kScaled: return ControlValue(value.value * mapping->scale);
    case ControlKind::kBoolean: return ControlValue(value.value != 0);
    case ControlKind::kExposureMenu:
      return ControlValue(value.value == V4L2_EXPOSURE_AUTO || value.value == V4L2_EXPOSURE_APERTURE_PRIORITY);
  }
  return FrameSource::GetControl(id);
}

Status V4l2Source::DoSetControl(ControlId id, const ControlValue& value) {
  const std::string name = ControlName(id);
  if (fd_ < 0)
    return Status(StatusCode::kFailedPrecondition, "control " + name + " of " + options_.device_path +
                                                       " needs the source opened first");
  if (id == ControlId::kFrameRate) {
    std::optional<double> fps = AsNumber(value);
    if (!fps) return Status(StatusCode::kInvalidArgument, "frame_rate takes a number of frames per second");
    return SetFrameRate(*fps);
  }
  if (id == ControlId::kPixelFormat || id == ControlId::kWidth || id == ControlId::kHeight)
    return Status(StatusCode::kUnsupported, "control " + name + " is read-only on v4l2: set it through Configure()");
  const ControlMapping* mapping = FindMapping(id);
  const DeviceControl* control = FindControl(id);
  if (mapping == nullptr || control == nullptr) return FrameSource::DoSetControl(id, value);
  const v4l2_queryctrl& info = control->info;
  if (info.flags & V4L2_CTRL_FLAG_READ_ONLY)
    return Status(StatusCode::kUnsupported, "control " + name + " is read-only on " + DeviceName());

  v4l2_control set{};
  set.id = mapping->cid;
  switch (mapping->kind) {
    case ControlKind::kScaled: {
      std::optional<double> number = AsNumber(value);
      if (!number) return Status(StatusCode::kInvalidArgument, "control " + name + " takes a number");
      double raw = std::round(*number / mapping->scale);
      if (raw < info.minimum || raw > info.maximum)
        return Status(StatusCode::kInvalidArgument,
                      "control " + name + " = " + NumberText(*number) + " is outside the range of " + DeviceName() +
                          " (" + NumberText(info.minimum * mapping->scale) + " to " +
                          NumberText(info.maximum * mapping->scale) + ")");
      int64_t step = std::max<int32_t>(1, info.step);
      int64_t snapped = info.minimum + (static_cast<int64_t>(raw) - info.minimum + step / 2) / step * step;
      set.value = static_cast<int32_t>(std::min<int64_t>(snapped, info.maximum));
      break;
    }
    case ControlKind::kBoolean: {
      std::optional<bool> on = AsBool(value);
      if (!on) return Status(StatusCode::kInvalidArgument, "control " + name + " takes true or false");
      set.value = *on ? 1 : 0;
      break;
    }
    case ControlKind::kExposureMenu: {
      std::optional<bool> on = AsBool(value);
      if (!on) return Status(StatusCode::kInvalidArgument, "control " + name + " takes true or false");
      if (*on && exposure_auto_on_ < 0)
        return Status(StatusCode::kUnsupported, DeviceName() + " has no automatic exposure mode");
      if (!*on && !exposure_manual_ok_)
        return Status(StatusCode::kUnsupported, DeviceName() + " has no manual exposure mode");
      set.value = *on ? exposure_auto_on_ : V4L2_EXPOSURE_MANUAL;
      break;
    }
  }
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_S_CTRL, &set) != 0) {
    int error = errno;
    if (error == EACCES && mapping->automatic != id)
      return Status(StatusCode::kFailedPrecondition, "control " + name + " of " + DeviceName() +
                                                         " is set automatically while " +
                                                         ControlName(mapping->automatic) + " is on; turn " +
                                                         ControlName(mapping->automatic) + " off first");
    if (error == EINVAL || error == ERANGE)
      return Status(StatusCode::kInvalidArgument, "control " + name + " = " + ControlValueToString(value) +
                                                      " was refused by " + DeviceName() + ": " + ErrnoText(error));
    return ErrnoStatus(("VIDIOC_S_CTRL " + name).c_str(), error);
  }
  return Status::Ok();
}

std::vector<ControlInfo> V4l2Source::ListControls() const {
  std::vector<ControlInfo> list;
  for (const DeviceControl& control : controls_) {
    const ControlMapping* mapping = FindMapping(control.id);
    const v4l2_queryctrl& info = control.info;
    // Booleans (and the exposure menu) are listed as false..true.
    ControlValue min = false, max = true, default_value = false;
    switch (mapping->kind) {
      case ControlKind::kScaled:
        min = info.minimum * mapping->scale;
        max = info.maximum * mapping->scale;
        default_value = info.default_value * mapping->scale;
        break;
      case ControlKind::kBoolean:
        default_value = info.default_value != 0;
        break;
      case ControlKind::kExposureMenu:
        default_value =
            info.default_value == V4L2_EXPOSURE_AUTO || info.default_value == V4L2_EXPOSURE_APERTURE_PRIORITY;
        break;
    }
    list.push_back(ControlInfo{control.id, std::move(min), std::move(max), std::move(default_value),
                               (info.flags & V4L2_CTRL_FLAG_READ_ONLY) != 0});
  }
  if (fd_ < 0) return list;
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  v4l2_format format{};
  format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_PARM, &parm) == 0 &&
      V4l2IoctlRetry(*syscalls_, fd_, VIDIOC_G_FMT, &format) == 0) {
    double current = FpsFromInterval(parm.parm.capture.timeperframe);
    RateOffer rates =
        QueryRates(*syscalls_, fd_, format.fmt.pix.pixelformat, cv::Size(format.fmt.pix.width, format.fmt.pix.height));
    double min_fps = current, max_fps = current;
    if (rates.range) {
      min_fps = rates.min_fps;
      max_fps = rates.max_fps;
    }
    for (const v4l2_fract& interval : rates.discrete) {
      min_fps = std::min(min_fps, FpsFromInterval(interval));
      max_fps = std::max(max_fps, FpsFromInterval(interval));
    }
    bool read_only = !(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME);
    list.push_back(ControlInfo{ControlId::kFrameRate, ControlValue(min_fps), ControlValue(max_fps),
                               ControlValue(current), read_only});
  }
  return list;
}

StatusOr<std::vector<DeviceInfo>> EnumerateV4l2Devices(V4l2Syscalls& syscalls, const std::string& dev_dir) {
  namespace fs = std::filesystem;
  std::vector<std::pair<int, std::string>> nodes;
  std::error_code error;
  for (fs::directory_iterator it(dev_dir, error), end; !error && it != end; it.increment(error)) {
    std::string name = it->path().filename().string();
    if (name.size() <= 5 || name.size() > 11 || name.compare(0, 5, "video") != 0) continue;
    if (!std::all_of(name.begin() + 5, name.end(), [](char c) { return c >= '0' && c <= '9'; })) continue;
    nodes.emplace_back(std::stoi(name.substr(5)), it->path().string());
  }
  if (error)
    return Status(StatusCode::kIoError, "cannot list " + dev_dir + " for video devices: " + error.message());
  std::sort(nodes.begin(), nodes.end());

  std::vector<DeviceInfo> devices;
  for (const auto& [number, path] : nodes) {
    int fd = syscalls.Open(path.c_str(), O_RDWR | O_NONBLOCK);
    if (fd < 0) {
      int open_error = errno;
      if (open_error == ENOENT || open_error == ENODEV || open_error == ENXIO) continue;  // gone meanwhile
      devices.push_back(DeviceInfo{"v4l2:" + path, "(cannot open)", "cannot open: " + ErrnoText(open_error), ""});
      continue;
    }
    v4l2_capability cap{};
    if (V4l2IoctlRetry(syscalls, fd, VIDIOC_QUERYCAP, &cap) != 0) {
      syscalls.Close(fd);
      continue;
    }
    uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
      syscalls.Close(fd);
      continue;
    }
    DeviceInfo info;
    info.uri = "v4l2:" + path;
    info.name.assign(reinterpret_cast<const char*>(cap.card), strnlen(reinterpret_cast<const char*>(cap.card), sizeof(cap.card)));
    std::vector<std::string> formats;
    for (uint32_t index = 0; index < 64; ++index) {
      v4l2_fmtdesc desc{};
      desc.index = index;
      desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (V4l2IoctlRetry(syscalls, fd, VIDIOC_ENUM_FMT, &desc) != 0) break;
      cv::Size largest = LargestSize(QuerySizes(syscalls, fd, desc.pixelformat));
      std::string text = FormatText(desc.pixelformat);
      if (largest.area() > 0) text += " up to " + SizeText(largest.width, largest.height);
      if (desc.flags & V4L2_FMT_FLAG_EMULATED) text += " (emulated)";
      formats.push_back(text);
    }
    std::string driver(reinterpret_cast<const char*>(cap.driver), strnlen(reinterpret_cast<const char*>(cap.driver), sizeof(cap.driver)));
    std::string bus(reinterpret_cast<const char*>(cap.bus_info), strnlen(reinterpret_cast<const char*>(cap.bus_info), sizeof(cap.bus_info)));
    info.details = "driver " + driver + ", bus " + bus + "; " + (formats.empty() ? "no formats" : Join(formats, ", "));
    devices.push_back(info);
    syscalls.Close(fd);
  }
  return devices;
}

Backend MakeV4l2Backend(std::shared_ptr<V4l2Syscalls> syscalls, std::string dev_dir) {
  Backend backend;
  backend.scheme = "v4l2";
  backend.description = "Video4Linux2 cameras (USB webcams, capture cards) through libv4l2: v4l2:/dev/videoN";
  backend.capabilities = kCapLive | kCapControls | kCapEnumerate;
  backend.built = true;
  backend.enumerate = [syscalls, dev_dir]() { return EnumerateV4l2Devices(*syscalls, dev_dir); };
  backend.create = [syscalls, dev_dir](const std::string& location) -> StatusOr<std::unique_ptr<FrameSource>> {
    V4l2Source::Options options;
    options.syscalls = syscalls;
    // "v4l2:2" is shorthand for the node /dev/video2.
    bool is_number = !location.empty() &&
                     std::all_of(location.begin(), location.end(), [](char c) { return c >= '0' && c <= '9'; });
    options.device_path = is_number ? dev_dir + "/video" + location : location;
    Status check = options.Check();
    if (!check.ok()) return check;
    return std::unique_ptr<FrameSource>(new V4l2Source(std::move(options)));
  };
  return backend;
}

Backend MakeV4l2Backend() { return MakeV4l2Backend(LibV4l2Syscalls(), "/dev"); }

}  // namespace viewsphere
