#include "capture/libcamera_source.h"

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>

#include <libcamera/camera_manager.h>
#include <libcamera/control_ids.h>
#include <libcamera/formats.h>
#include <libcamera/framebuffer.h>
#include <libcamera/property_ids.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/folder_source.h"  // DecodeImageInto
#include "capture/uri.h"

namespace viewsphere {

namespace lc = libcamera;

namespace {

struct FormatPair {
  PixelFormat ours;
  lc::PixelFormat theirs;
};
// Also the order of preference when the app leaves the format to the camera.
const std::array<FormatPair, 9> kFormats = {{
    {PixelFormat::kBGR8, lc::formats::RGB888},
    {PixelFormat::kRGB8, lc::formats::BGR888},
    {PixelFormat::kYUYV, lc::formats::YUYV},
    {PixelFormat::kMJPEG, lc::formats::MJPEG},
    {PixelFormat::kGray8, lc::formats::R8},
    {PixelFormat::kBayerRG8, lc::formats::SRGGB8},
    {PixelFormat::kBayerGR8, lc::formats::SGRBG8},
    {PixelFormat::kBayerGB8, lc::formats::SGBRG8},
    {PixelFormat::kBayerBG8, lc::formats::SBGGR8},
}};

std::string SizeText(int width, int height) { return std::to_string(width) + "x" + std::to_string(height); }

std::optional<double> AsNumber(const ControlValue& value) {
  if (const auto* d = std::get_if<double>(&value)) return std::isfinite(*d) ? std::optional<double>(*d) : std::nullopt;
  if (const auto* i = std::get_if<int64_t>(&value)) return static_cast<double>(*i);
  return std::nullopt;
}

std::optional<bool> AsFlag(const ControlValue& value) {
  if (const auto* b = std::get_if<bool>(&value)) return *b;
  if (const auto* i = std::get_if<int64_t>(&value)) {
    if (*i == 0 || *i == 1) return *i == 1;
  }
  return std::nullopt;
}

// A scalar libcamera value as a double; nullopt for arrays, strings, none.
std::optional<double> LcNumber(const lc::ControlValue& value) {
  if (value.isArray()) return std::nullopt;
  switch (value.type()) {
    case lc::ControlTypeBool: return value.get<bool>() ? 1.0 : 0.0;
    case lc::ControlTypeByte: return static_cast<double>(value.get<uint8_t>());
    case lc::ControlTypeInteger32: return static_cast<double>(value.get<int32_t>());
    case lc::ControlTypeInteger64: return static_cast<double>(value.get<int64_t>());
    case lc::ControlTypeFloat: return static_cast<double>(value.get<float>());
    default: return std::nullopt;
  }
}

double GainToDb(double linear) { return 20.0 * std::log10(linear); }
double DbToGain(double db) { return std::pow(10.0, db / 20.0); }

// The process-wide CameraManager (libcamera allows one per process).
struct ManagerHolder {
  std::unique_ptr<lc::CameraManager> manager;
  int start_result = 0;
  ManagerHolder() {
    setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", /*overwrite=*/0);
    manager = std::make_unique<lc::CameraManager>();
    start_result = manager->start();
  }
  ~ManagerHolder() {
    if (start_result == 0) manager->stop();
  }
};

StatusOr<lc::CameraManager*> SharedCameraManager() {
  static ManagerHolder holder;
  if (holder.start_result != 0)
    return Status(StatusCode::kUnavailable, std::string("libcamera could not start its camera manager (") +
                                                std::strerror(-holder.start_result) +
                                                "); check that /dev/media* exists and is readable by this user");
  return holder.manager.get();
}

std::vector<std::string> CameraIds(lc::CameraManager* manager) {
  std::vector<std::string> ids;
  for (const std::shared_ptr<lc::Camera>& camera : manager->cameras()) ids.push_back(camera->id());
  return ids;
}

std::string RoleName(lc::StreamRole role) {
  switch (role) {
    case lc::StreamRole::Raw: return "raw";
    case lc::StreamRole::StillCapture: return "still";
    case lc::StreamRole::VideoRecording: return "video";
    case lc::StreamRole::Viewfinder: return "viewfinder";
  }
  return "unknown";
}

}  // namespace

std::optional<lc::PixelFormat> ToLibcameraPixelFormat(PixelFormat format) {
  for (const FormatPair& pair : kFormats)
    if (pair.ours == format) return pair.theirs;
  return std::nullopt;
}

std::optional<PixelFormat> FromLibcameraPixelFormat(const lc::PixelFormat& format) {
  for (const FormatPair& pair : kFormats)
    if (pair.theirs == format) return pair.ours;
  return std::nullopt;
}

Status ApplyStreamConfig(const StreamConfig& config, lc::StreamConfiguration* stream) {
  if (config.width > 0) stream->size.width = static_cast<unsigned int>(config.width);
  if (config.height > 0) stream->size.height = static_cast<unsigned int>(config.height);
  if (config.pixel_format == PixelFormat::kAny) {
    if (!FromLibcameraPixelFormat(stream->pixelFormat)) {
      const std::vector<lc::PixelFormat> offered = stream->formats().pixelformats();
      for (const FormatPair& pair : kFormats) {
        if (std::find(offered.begin(), offered.end(), pair.theirs) != offered.end()) {
          stream->pixelFormat = pair.theirs;
          break;
        }
      }
    }
  } else {
    std::optional<lc::PixelFormat> format = ToLibcameraPixelFormat(config.pixel_format);
    if (!format)
      return Status(StatusCode::kUnsupported, std::string("libcamera has no pixel format for ") +
                                                  PixelFormatName(config.pixel_format) +
                                                  "; use BGR8, RGB8, YUYV, MJPEG, Mono8 or an 8-bit Bayer format");
    stream->pixelFormat = *format;
  }
  stream->bufferCount = static_cast<unsigned int>(config.buffer_count);
  return Status::Ok();
}

void ReadStreamConfig(const lc::StreamConfiguration& stream, StreamConfig* config) {
  config->width = static_cast<int>(stream.size.width);
  config->height = static_cast<int>(stream.size.height);
  config->pixel_format = FromLibcameraPixelFormat(stream.pixelFormat).value_or(PixelFormat::kAny);
  config->buffer_count = std::clamp(static_cast<int>(stream.bufferCount), 1, 64);
}

ConfigStatus MapValidateStatus(lc::CameraConfiguration::Status status, const StreamConfig& requested,
                               const StreamConfig& result, std::string* message) {
  std::vector<std::string> changes;
  if ((requested.width > 0 && requested.width != result.width) ||
      (requested.height > 0 && requested.height != result.height))
    changes.push_back("size " + SizeText(requested.width, requested.height) + " -> " +
                      SizeText(result.width, result.height));
  if (requested.pixel_format != PixelFormat::kAny && requested.pixel_format != result.pixel_format)
    changes.push_back(std::string("pixel format ") + PixelFormatName(requested.pixel_format) + " -> " +
                      PixelFormatName(result.pixel_format));
  if (requested.buffer_count != result.buffer_count)
    changes.push_back("buffer_count " + std::to_string(requested.buffer_count) + " -> " +
                      std::to_string(result.buffer_count));
  std::string joined;
  for (const std::string& change : changes) joined += (joined.empty() ? "" : "; ") + change;
  switch (status) {
    case lc::CameraConfiguration::Valid:
      return ConfigStatus::kValid;
    case lc::CameraConfiguration::Adjusted:
      if (message)
        *message = "libcamera adjusted the configuration: " +
                   (joined.empty() ? std::string("stride or colour space changed") : joined);
      return ConfigStatus::kAdjusted;
    case lc::CameraConfiguration::Invalid:
      break;
  }
  if (message)
    *message = "libcamera rejected the configuration (" + SizeText(requested.width, requested.height) + " " +
               PixelFormatName(requested.pixel_format) +
               "); choose a size and pixel format the camera supports (`libcamera-hello --list-cameras` lists them)";
  return ConfigStatus::kInvalid;
}

const lc::ControlId* LibcameraControlFor(ControlId id) {
  switch (id) {
    case ControlId::kExposureUs: return &lc::controls::ExposureTime;
    case ControlId::kAutoExposure: return &lc::controls::AeEnable;
    case ControlId::kGainDb: return &lc::controls::AnalogueGain;
    case ControlId::kFocus: return &lc::controls::LensPosition;
    case ControlId::kAutoFocus: return &lc::controls::AfMode;
    case ControlId::kWhiteBalanceK: return &lc::controls::ColourTemperature;
    case ControlId::kAutoWhiteBalance: return &lc::controls::AwbEnable;
    case ControlId::kFrameRate: return &lc::controls::FrameDurationLimits;
    default: return nullptr;
  }
}

Status ToLibcameraControl(ControlId id, const ControlValue& value, lc::ControlList* list) {
  const std::string name = ControlName(id);
  const std::optional<double> number = AsNumber(value);
  const std::optional<bool> flag = AsFlag(value);
  auto need_number = [&](double min, double max) -> Status {
    if (!number)
      return Status(StatusCode::kInvalidArgument, "control " + name + " needs a number, not '" +
                                                      ControlValueToString(value) + "'");
    if (*number < min || *number > max)
      return Status(StatusCode::kInvalidArgument, "control " + name + " = " + ControlValueToString(value) +
                                                      " is out of range [" + std::to_string(min) + ", " +
                                                      std::to_string(max) + "]");
    return Status::Ok();
  };
  auto need_flag = [&]() -> Status {
    if (!flag)
      return Status(StatusCode::kInvalidArgument, "control " + name + " needs true or false, not '" +
                                                      ControlValueToString(value) + "'");
    return Status::Ok();
  };
  switch (id) {
    case ControlId::kExposureUs:
      VS_RETURN_IF_ERROR(need_number(1.0, std::numeric_limits<int32_t>::max()));
      list->set(lc::controls::ExposureTime, static_cast<int32_t>(std::llround(*number)));
      return Status::Ok();
    case ControlId::kAutoExposure:
      VS_RETURN_IF_ERROR(need_flag());
      list->set(lc::controls::AeEnable, *flag);
      return Status::Ok();
    case ControlId::kGainDb:
      VS_RETURN_IF_ERROR(need_number(-40.0, 60.0));
      list->set(lc::controls::AnalogueGain, static_cast<float>(DbToGain(*number)));
      return Status::Ok();
    case ControlId::kFocus:
      VS_RETURN_IF_ERROR(need_number(0.0, 1000.0));
      list->set(lc::controls::LensPosition, static_cast<float>(*number));
      return Status::Ok();
    case ControlId::kAutoFocus:
      VS_RETURN_IF_ERROR(need_flag());
      list->set(lc::controls::AfMode, static_cast<int32_t>(*flag ? lc::controls::AfModeContinuous
                                                                  : lc::controls::AfModeManual));
      return Status::Ok();
    case ControlId::kWhiteBalanceK:
      VS_RETURN_IF_ERROR(need_number(1000.0, 40000.0));
      list->set(lc::controls::ColourTemperature, static_cast<int32_t>(std::llround(*number)));
      return Status::Ok();
    case ControlId::kAutoWhiteBalance:
      VS_RETURN_IF_ERROR(need_flag());
      list->set(lc::controls::AwbEnable, *flag);
      return Status::Ok();
    case ControlId::kFrameRate: {
      VS_RETURN_IF_ERROR(need_number(0.01, 10000.0));
      const int64_t duration_us = std::llround(1e6 / *number);
      list->set(lc::controls::FrameDurationLimits, {duration_us, duration_us});
      return Status::Ok();
    }
    default:
      return Status(StatusCode::kUnsupported,
                    "control " + name + " has no libcamera equivalent (size and pixel format are set by Configure)");
  }
}

std::optional<ControlValue> FromLibcameraControls(ControlId id, const lc::ControlList& list) {
  switch (id) {
    case ControlId::kExposureUs:
      if (auto v = list.get(lc::controls::ExposureTime)) return ControlValue(static_cast<double>(*v));
      break;
    case ControlId::kAutoExposure:
      if (auto v = list.get(lc::controls::AeEnable)) return ControlValue(*v);
      break;
    case ControlId::kGainDb:
      if (auto v = list.get(lc::controls::AnalogueGain); v && *v > 0) return ControlValue(GainToDb(*v));
      break;
    case ControlId::kFocus:
      if (auto v = list.get(lc::controls::LensPosition)) return ControlValue(static_cast<double>(*v));
      break;
    case ControlId::kAutoFocus:
      if (auto v = list.get(lc::controls::AfMode)) return ControlValue(*v != lc::controls::AfModeManual);
      break;
    case ControlId::kWhiteBalanceK:
      if (auto v = list.get(lc::controls::ColourTemperature)) return ControlValue(static_cast<double>(*v));
      break;
    case ControlId::kAutoWhiteBalance:
      if (auto v = list.get(lc::controls::AwbEnable)) return ControlValue(*v);
      break;
    case ControlId::kFrameRate:
      // Metadata reports the actual FrameDuration; a control list the limits.
      if (auto v = list.get(lc::controls::FrameDuration); v && *v > 0) return ControlValue(1e6 / *v);
      if (auto v = list.get(lc::controls::FrameDurationLimits); v && (*v)[0] > 0)
        return ControlValue(1e6 / static_cast<double>((*v)[0]));
      break;
    default:
      break;
  }
  return std::nullopt;
}

std::optional<ControlInfo> FromLibcameraControlInfo(ControlId id, const lc::ControlInfo& info) {
  const std::optional<double> min = LcNumber(info.min());
  const std::optional<double> max = LcNumber(info.max());
  const std::optional<double> def = LcNumber(info.def());
  if (!min || !max) return std::nullopt;
  ControlInfo out;
  out.id = id;
  switch (id) {
    case ControlId::kAutoExposure:
    case ControlId::kAutoWhiteBalance:
      out.min = false;
      out.max = true;
      out.default_value = def.value_or(1.0) != 0.0;
      return out;
    case ControlId::kAutoFocus:
      out.min = false;
      out.max = true;
      out.default_value = def.has_value() && *def != static_cast<double>(lc::controls::AfModeManual);
      return out;
    case ControlId::kGainDb:
      if (*min <= 0 || *max <= 0) return std::nullopt;
      out.min = GainToDb(*min);
      out.max = GainToDb(*max);
      out.default_value = GainToDb(def && *def > 0 ? *def : *min);
      return out;
    case ControlId::kFrameRate:
      // Longer frame durations mean lower rates: the limits swap.
      if (*min <= 0 || *max <= 0) return std::nullopt;
      out.min = 1e6 / *max;
      out.max = 1e6 / *min;
      out.default_value = 1e6 / (def && *def > 0 ? *def : *min);
      return out;
    case ControlId::kExposureUs:
    case ControlId::kFocus:
    case ControlId::kWhiteBalanceK:
      out.min = *min;
      out.max = *max;
      out.default_value = def.value_or(*min);
      return out;
    default:
      return std::nullopt;
  }
}

Status ConvertLibcameraFrame(PixelFormat format, const uint8_t* data, size_t bytes, int width, int height,
                             int stride, cv::Mat* out) {
  VS_CHECK(out->cols == width && out->rows == height);
  void* pixels = const_cast<uint8_t*>(data);
  auto need = [&](int bytes_per_pixel) -> Status {
    const int min_stride = width * bytes_per_pixel;
    if (stride < min_stride || static_cast<size_t>(stride) * static_cast<size_t>(height) > bytes)
      return Status(StatusCode::kCorrupt, "libcamera buffer of " + std::to_string(bytes) + " bytes is too small for " +
                                              SizeText(width, height) + " " + PixelFormatName(format) +
                                              " with stride " + std::to_string(stride));
    return Status::Ok();
  };
  int bayer_code = -1;
  switch (format) {
    case PixelFormat::kBGR8:
      VS_RETURN_IF_ERROR(need(3));
      cv::Mat(height, width, CV_8UC3, pixels, static_cast<size_t>(stride)).copyTo(*out);
      return Status::Ok();
    case PixelFormat::kRGB8:
      VS_RETURN_IF_ERROR(need(3));
      cv::cvtColor(cv::Mat(height, width, CV_8UC3, pixels, static_cast<size_t>(stride)), *out, cv::COLOR_RGB2BGR);
      return Status::Ok();
    case PixelFormat::kGray8:
      VS_RETURN_IF_ERROR(need(1));
      cv::Mat(height, width, CV_8UC1, pixels, static_cast<size_t>(stride)).copyTo(*out);
      return Status::Ok();
    case PixelFormat::kYUYV:
      VS_RETURN_IF_ERROR(need(2));
      cv::cvtColor(cv::Mat(height, width, CV_8UC2, pixels, static_cast<size_t>(stride)), *out,
                   cv::COLOR_YUV2BGR_YUYV);
      return Status::Ok();
    case PixelFormat::kMJPEG: {
      const cv::Mat decoded = DecodeImageInto(data, bytes, cv::IMREAD_COLOR, *out, nullptr);
      if (decoded.cols != width || decoded.rows != height)
        return Status(StatusCode::kCorrupt, "libcamera delivered an MJPEG frame that does not decode to " +
                                                SizeText(width, height));
      if (decoded.data != out->data) decoded.copyTo(*out);
      return Status::Ok();
    }
    // OpenCV names a Bayer pattern by the second row's 2nd and 3rd pixels.
    case PixelFormat::kBayerRG8: bayer_code = cv::COLOR_BayerBG2BGR; break;
    case PixelFormat::kBayerGR8: bayer_code = cv::COLOR_BayerGB2BGR; break;
    case PixelFormat::kBayerGB8: bayer_code = cv::COLOR_BayerGR2BGR; break;
    case PixelFormat::kBayerBG8: bayer_code = cv::COLOR_BayerRG2BGR; break;
    default:
      return Status(StatusCode::kUnsupported,
                    std::string("cannot convert libcamera frames of format ") + PixelFormatName(format));
  }
  VS_RETURN_IF_ERROR(need(1));
  cv::cvtColor(cv::Mat(height, width, CV_8UC1, pixels, static_cast<size_t>(stride)), *out, bayer_code);
  return Status::Ok();
}

Status LibcameraCameraNotFound(const std::string& id, const std::vector<std::string>& available) {
  std::string listed;
  for (const std::string& camera : available) listed += (listed.empty() ? "" : ", ") + camera;
  if (listed.empty()) listed = "none detected";
  return Status(StatusCode::kNotFound,
                "libcamera found no camera '" + id + "' (" + std::to_string(available.size()) +
                    (available.size() == 1 ? " camera: " : " cameras: ") + listed +
                    "; on a Raspberry Pi check the ribbon cable / `libcamera-hello --list-cameras`)");
}

StatusOr<std::vector<DeviceInfo>> EnumerateLibcameraCameras() {
  StatusOr<lc::CameraManager*> manager = SharedCameraManager();
  if (!manager.ok()) return manager.status();
  std::vector<DeviceInfo> devices;
  for (const std::shared_ptr<lc::Camera>& camera : (*manager)->cameras()) {
    DeviceInfo device;
    device.uri = "libcamera:" + camera->id();
    const lc::ControlList& properties = camera->properties();
    device.name = properties.get(lc::properties::Model).value_or(camera->id());
    if (auto size = properties.get(lc::properties::PixelArraySize))
      device.details = "sensor " + SizeText(static_cast<int>(size->width), static_cast<int>(size->height));
    if (auto location = properties.get(lc::properties::Location)) {
      const char* where = *location == lc::properties::CameraLocationFront  ? "front"
                          : *location == lc::properties::CameraLocationBack ? "back"
                                                                            : "external";
      device.details += (device.details.empty() ? "" : ", ") + std::string(where);
    }
    devices.push_back(std::move(device));
  }
  return devices;
}

// ---------------------------------------------------------------------------
// LibcameraSource

LibcameraSource::LibcameraSource(std::string id, lc::StreamRole role)
    : id_(std::move(id)),
      role_(role),
      pending_controls_(lc::controls::controls),
      last_metadata_(lc::controls::controls) {}

LibcameraSource::~LibcameraSource() { Close(); }

SourceInfo LibcameraSource::Info() const {
  SourceInfo info;
  info.uri = "libcamera:" + id_;
  info.backend = "libcamera";
  info.model = model_;
  return info;
}

SourceStats LibcameraSource::Stats() const {
  SourceStats stats;
  stats.delivered = delivered_.load();
  stats.dropped = dropped_.load();
  stats.errors = errors_.load();
  return stats;
}

Status LibcameraSource::DoOpen() {
  StatusOr<lc::CameraManager*> manager = SharedCameraManager();
  if (!manager.ok()) return manager.status();
  camera_ = (*manager)->get(id_);
  const std::vector<std::shared_ptr<lc::Camera>> cameras = (*manager)->cameras();
  if (!camera_ && !id_.empty() && std::all_of(id_.begin(), id_.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    const size_t index = std::strtoul(id_.c_str(), nullptr, 10);
    if (index < cameras.size()) camera_ = cameras[index];
  }
  if (!camera_) return LibcameraCameraNotFound(id_, CameraIds(*manager));
  if (camera_->acquire() < 0) {
    camera_.reset();
    return Status(StatusCode::kBusy, "libcamera camera " + id_ +
                                         " is in use by another process; close it there (libcamera-hello, "
                                         "another viewsphere) and retry");
  }
  model_ = camera_->properties().get(lc::properties::Model).value_or(camera_->id());
  return Status::Ok();
}

ConfigStatus LibcameraSource::DoConfigure(StreamConfig* config, std::string* message) {
  camera_config_ = camera_->generateConfiguration({role_});
  if (!camera_config_ || camera_config_->empty()) {
    *message = "libcamera camera " + id_ + " cannot produce a " + RoleName(role_) +
               " stream; try ?role=viewfinder or ?role=still";
    return ConfigStatus::kInvalid;
  }
  lc::StreamConfiguration& stream = camera_config_->at(0);
  const StreamConfig requested = *config;
  Status applied = ApplyStreamConfig(*config, &stream);
  if (!applied.ok()) {
    *message = applied.message();
    return ConfigStatus::kInvalid;
  }
  const lc::CameraConfiguration::Status validation = camera_config_->validate();
  StreamConfig result = *config;
  ReadStreamConfig(stream, &result);
  if (validation != lc::CameraConfiguration::Invalid && result.pixel_format == PixelFormat::kAny) {
    *message = "libcamera camera " + id_ + " only offers " + stream.pixelFormat.toString() +
               " for this stream, which viewsphere cannot convert; request BGR8, YUYV or MJPEG";
    return ConfigStatus::kInvalid;
  }
  ConfigStatus status = MapValidateStatus(validation, requested, result, message);
  if (status == ConfigStatus::kInvalid) return status;
  if (result.offset_x != 0 || result.offset_y != 0) {
    result.offset_x = result.offset_y = 0;
    *message += std::string(message->empty() ? "" : "; ") + "ROI offset -> 0 (not supported through libcamera)";
    status = ConfigStatus::kAdjusted;
  }
  if (int r = camera_->configure(camera_config_.get()); r < 0) {
    *message = "libcamera could not configure camera " + id_ + " (" + std::strerror(-r) + ")";
    return ConfigStatus::kInvalid;
  }
  stream_ = stream.stream();
  format_ = result.pixel_format;
  width_ = result.width;
  height_ = result.height;
  stride_ = static_cast<int>(stream.stride);
  if (result.frame_rate > 0) {
    lc::ControlList rate(lc::controls::controls);
    if (ToLibcameraControl(ControlId::kFrameRate, result.frame_rate, &rate).ok()) {
      std::lock_guard<std::mutex> lock(controls_mutex_);
      for (const auto& [key, value] : rate) pending_controls_.set(key, value);
      set_controls_[ControlId::kFrameRate] = result.frame_rate;
    }
  }
  *config = result;
  return status;
}

void LibcameraSource::ReleaseBuffers() {
  requests_.clear();
  for (auto& [buffer, plane] : planes_)
    if (plane.address) munmap(plane.address, plane.mapped_length);
  planes_.clear();
  if (allocator_ && stream_) allocator_->free(stream_);
  allocator_.reset();
}

Status LibcameraSource::DoStart() {
  allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
  if (allocator_->allocate(stream_) < 0) {
    allocator_.reset();
    return Status(StatusCode::kUnavailable, "libcamera could not allocate frame buffers for camera " + id_ +
                                                "; lower buffer_count or close other camera apps");
  }
  for (const std::unique_ptr<lc::FrameBuffer>& buffer : allocator_->buffers(stream_)) {
    const lc::FrameBuffer::Plane& plane = buffer->planes()[0];
    const size_t offset = plane.offset == lc::FrameBuffer::Plane::kInvalidOffset ? 0 : plane.offset;
    MappedPlane mapped;
    mapped.mapped_length = offset + plane.length;
    mapped.address = mmap(nullptr, mapped.mapped_length, PROT_READ, MAP_SHARED, plane.fd.get(), 0);
    if (mapped.address == MAP_FAILED) {
      const int error = errno;
      ReleaseBuffers();
      return Status(StatusCode::kIoError,
                    std::string("cannot map a libcamera frame buffer: ") + std::strerror(error));
    }
    mapped.data = static_cast<const uint8_t*>(mapped.address) + offset;
    mapped.length = plane.length;
    planes_[buffer.get()] = mapped;
    std::unique_ptr<lc::Request> request = camera_->createRequest();
    if (!request || request->addBuffer(stream_, buffer.get()) < 0) {
      ReleaseBuffers();
      return Status(StatusCode::kInternal, "cannot create a libcamera request for camera " + id_);
    }
    requests_.push_back(std::move(request));
  }
  pool_ = BufferPool::Create(config().buffer_count);
  queue_ = std::make_unique<FrameQueue>(static_cast<size_t>(config().buffer_count));
  first_sequence_.reset();
  camera_->requestCompleted.connect(this, &LibcameraSource::OnRequestCompleted);
  camera_->disconnected.connect(this, &LibcameraSource::OnDisconnected);
  lc::ControlList start_controls(lc::controls::controls);
  {
    std::lock_guard<std::mutex> lock(controls_mutex_);
    start_controls = pending_controls_;
    pending_controls_.clear();
  }
  streaming_ = true;
  if (int r = camera_->start(&start_controls); r < 0) {
    streaming_ = false;
    camera_->requestCompleted.disconnect(this);
    camera_->disconnected.disconnect(this);
    ReleaseBuffers();
    return Status(StatusCode::kUnavailable,
                  "libcamera could not start camera " + id_ + " (" + std::strerror(-r) + ")");
  }
  for (const std::unique_ptr<lc::Request>& request : requests_) {
    if (int r = camera_->queueRequest(request.get()); r < 0) {
      (void)DoStop();
      return Status(StatusCode::kUnavailable,
                    "libcamera could not queue a request on camera " + id_ + " (" + std::strerror(-r) + ")");
    }
  }
  return Status::Ok();
}

void LibcameraSource::OnRequestCompleted(lc::Request* request) {
  if (request->status() == lc::Request::RequestCancelled) return;
  const lc::Request::BufferMap& buffers = request->buffers();
  if (!buffers.empty()) {
    const lc::FrameBuffer* buffer = buffers.begin()->second;
    const lc::FrameMetadata& metadata = buffer->metadata();
    {
      std::lock_guard<std::mutex> lock(controls_mutex_);
      last_metadata_ = request->metadata();
    }
    auto plane = planes_.find(buffer);
    if (metadata.status != lc::FrameMetadata::FrameSuccess || plane == planes_.end()) {
      ++errors_;
    } else {
      cv::Mat image;
      std::shared_ptr<void> lease;
      const int type = format_ == PixelFormat::kGray8 ? CV_8UC1 : CV_8UC3;
      if (!pool_->Acquire(height_, width_, type, &image, &lease)) {
        ++dropped_;
      } else {
        const size_t used = metadata.planes().empty() ? plane->second.length
                                                      : std::min<size_t>(metadata.planes()[0].bytesused,
                                                                         plane->second.length);
        Status converted = ConvertLibcameraFrame(format_, plane->second.data,
                                                 format_ == PixelFormat::kMJPEG ? used : plane->second.length,
                                                 width_, height_, stride_, &image);
        if (!converted.ok()) {
          ++errors_;
        } else {
          if (!first_sequence_) first_sequence_ = metadata.sequence;
          Frame frame;
          frame.image = image;
          frame.lease = std::move(lease);
          frame.sequence = metadata.sequence - *first_sequence_;
          frame.timestamp_ns = static_cast<int64_t>(metadata.timestamp);
          frame.source_format = format_;
          frame.copies = 1;  // mapped dmabuf -> pooled buffer (conversion)
          if (queue_->Push(std::move(frame))) ++delivered_;
          else ++dropped_;
        }
      }
    }
  }
  if (!streaming_) return;
  request->reuse(lc::Request::ReuseBuffers);
  {
    std::lock_guard<std::mutex> lock(controls_mutex_);
    if (!pending_controls_.empty()) {
      for (const auto& [key, value] : pending_controls_) request->controls().set(key, value);
      pending_controls_.clear();
    }
  }
  camera_->queueRequest(request);
}

void LibcameraSource::OnDisconnected() {
  streaming_ = false;
  if (queue_)
    queue_->Fail(Status(StatusCode::kDeviceLost, "libcamera camera " + id_ +
                                                     " was disconnected; reconnect it and start again"));
}

Status LibcameraSource::DoNext(Frame* frame, std::chrono::milliseconds timeout) {
  return queue_->Pop(frame, timeout);
}

Status LibcameraSource::DoStop() {
  streaming_ = false;
  const int r = camera_->stop();  // completes outstanding requests as cancelled
  camera_->requestCompleted.disconnect(this);
  camera_->disconnected.disconnect(this);
  ReleaseBuffers();
  if (r < 0)
    return Status(StatusCode::kDeviceLost, "libcamera could not stop camera " + id_ + " (" + std::strerror(-r) + ")");
  return Status::Ok();
}

void LibcameraSource::DoClose() {
  camera_config_.reset();
  stream_ = nullptr;
  if (camera_) {
    camera_->release();
    camera_.reset();
  }
}

std::vector<ControlInfo> LibcameraSource::ListControls() const {
  std::vector<ControlInfo> list;
  if (!camera_) return list;
  const lc::ControlInfoMap& available = camera_->controls();
  for (ControlId id : {ControlId::kExposureUs, ControlId::kAutoExposure, ControlId::kGainDb, ControlId::kFocus,
                       ControlId::kAutoFocus, ControlId::kWhiteBalanceK, ControlId::kAutoWhiteBalance,
                       ControlId::kFrameRate}) {
    auto it = available.find(LibcameraControlFor(id));
    if (it == available.end()) continue;
    if (std::optional<ControlInfo> info = FromLibcameraControlInfo(id, it->second)) list.push_back(*info);
  }
  return list;
}

StatusOr<ControlValue> LibcameraSource::GetControl(ControlId id) const {
  if (width_ > 0) {
    if (id == ControlId::kWidth) return ControlValue(int64_t{width_});
    if (id == ControlId::kHeight) return ControlValue(int64_t{height_});
    if (id == ControlId::kPixelFormat) return ControlValue(std::string(PixelFormatName(format_)));
  }
  const lc::ControlId* control = LibcameraControlFor(id);
  if (camera_ && control && camera_->controls().find(control) != camera_->controls().end()) {
    std::lock_guard<std::mutex> lock(controls_mutex_);
    if (std::optional<ControlValue> value = FromLibcameraControls(id, last_metadata_)) return *value;
    if (auto it = set_controls_.find(id); it != set_controls_.end()) return it->second;
    if (auto info = FromLibcameraControlInfo(id, camera_->controls().at(control))) return info->default_value;
  }
  return FrameSource::GetControl(id);
}

Status LibcameraSource::DoSetControl(ControlId id, const ControlValue& value) {
  const lc::ControlId* control = LibcameraControlFor(id);
  if (!control) return FrameSource::DoSetControl(id, value);
  if (camera_->controls().find(control) == camera_->controls().end())
    return Status(StatusCode::kUnsupported, "libcamera camera " + id_ + " has no " + control->name() + " control");
  lc::ControlList list(lc::controls::controls);
  VS_RETURN_IF_ERROR(ToLibcameraControl(id, value, &list));
  std::lock_guard<std::mutex> lock(controls_mutex_);
  for (const auto& [key, converted] : list) pending_controls_.set(key, converted);
  set_controls_[id] = value;
  return Status::Ok();
}

Backend MakeLibcameraBackend() {
  Backend backend;
  backend.scheme = "libcamera";
  backend.description = "libcamera " + lc::CameraManager::version() + " cameras (Raspberry Pi CSI, UVC, ...)";
  backend.capabilities = kCapLive | kCapControls | kCapEnumerate;
  backend.built = true;
  backend.enumerate = EnumerateLibcameraCameras;
  backend.create = [](const std::string& location) -> StatusOr<std::unique_ptr<FrameSource>> {
    StatusOr<UriLocation> uri = ParseUriLocation("libcamera", location);
    if (!uri.ok()) return uri.status();
    const std::string& id = uri->path;
    if (id.empty())
      return Status(StatusCode::kInvalidArgument,
                    "libcamera: needs a camera id or index, e.g. libcamera:0 (`viewsphere cameras` lists them)");
    VS_RETURN_IF_ERROR(uri->RejectUnknownKeys({"role"}));
    lc::StreamRole role = lc::StreamRole::Viewfinder;
    for (const UriParam& param : uri->params) {
      const std::string& value = param.value;
      if (value == "viewfinder") role = lc::StreamRole::Viewfinder;
      else if (value == "still") role = lc::StreamRole::StillCapture;
      else if (value == "video") role = lc::StreamRole::VideoRecording;
      else if (value == "raw") role = lc::StreamRole::Raw;
      else
        return Status(StatusCode::kInvalidArgument, "role=" + value + " in '" + uri->uri() +
                                                        "' is not one of viewfinder, still, video, raw");
    }
    return std::unique_ptr<FrameSource>(new LibcameraSource(id, role));
  };
  return backend;
}

}  // namespace viewsphere
