#include "capture/video_source.h"

#include <cmath>
#include <filesystem>
#include <optional>

#include "capture/source_registry.h"
#include "capture/uri.h"

namespace viewsphere {

namespace fs = std::filesystem;

Status VideoSourceOptions::Check() const {
  if (!std::isfinite(fps) || fps < 0.0 || fps > 10000.0)
    return Status(StatusCode::kInvalidArgument, "video replay fps must be in [0, 10000] (0 = as fast as possible)");
  if (real_time && fps > 0.0)
    return Status(StatusCode::kInvalidArgument,
                  "realtime=1 paces the replay by the video's own timestamps; do not also set fps");
  if (api != "ffmpeg" && api != "any")
    return Status(StatusCode::kInvalidArgument, "api=" + api + " is not known; use api=ffmpeg or api=any");
  return Status::Ok();
}

StatusOr<VideoSourceOptions> ParseVideoLocation(const std::string& location, std::string* path) {
  StatusOr<UriLocation> uri = ParseUriLocation("video", location);
  if (!uri.ok()) return uri.status();
  *path = uri->path;
  if (path->empty())
    return Status(StatusCode::kInvalidArgument, "video: needs a file, e.g. video:/data/walk.mp4?realtime=1");
  VS_RETURN_IF_ERROR(uri->RejectUnknownKeys({"fps", "realtime", "loop", "api"}));
  VideoSourceOptions options;
  for (const UriParam& param : uri->params) {
    const std::string& key = param.key;
    const std::string& value = param.value;
    StatusOr<bool> pacing = ParseReplayPacingParam(*uri, param, &options);
    if (!pacing.ok()) return pacing.status();
    if (*pacing) continue;
    if (key == "api") {
      options.api = value;
    }
  }
  VS_RETURN_IF_ERROR(options.Check());
  return options;
}

VideoSource::VideoSource(std::string path, VideoSourceOptions options)
    : path_(std::move(path)), options_(std::move(options)) {
  VS_CHECK(options_.Check().ok());
}

VideoSource::~VideoSource() { Close(); }

SourceInfo VideoSource::Info() const {
  SourceInfo info;
  info.uri = "video:" + path_;
  info.backend = "video";
  info.model = fs::path(path_).filename().string();
  return info;
}

SourceStats VideoSource::Stats() const {
  SourceStats stats;
  stats.delivered = producer_.delivered();
  stats.errors = errors_.load();
  return stats;
}

std::vector<ControlInfo> VideoSource::ListControls() const {
  if (width_ == 0) return {};
  return {{ControlId::kWidth, int64_t{width_}, int64_t{width_}, int64_t{width_}, true},
          {ControlId::kHeight, int64_t{height_}, int64_t{height_}, int64_t{height_}, true},
          {ControlId::kPixelFormat, std::string("BGR8"), std::string("BGR8"), std::string("BGR8"), true}};
}

StatusOr<ControlValue> VideoSource::GetControl(ControlId id) const {
  if (width_ != 0) {
    if (id == ControlId::kWidth) return ControlValue(int64_t{width_});
    if (id == ControlId::kHeight) return ControlValue(int64_t{height_});
    if (id == ControlId::kPixelFormat) return ControlValue(std::string("BGR8"));
  }
  return FrameSource::GetControl(id);
}

Status VideoSource::OpenCapture(cv::VideoCapture* capture) const {
  try {
    capture->open(path_, cv::CAP_FFMPEG);
    if (!capture->isOpened() && options_.api == "any") capture->open(path_, cv::CAP_ANY);
  } catch (const cv::Exception&) {
    capture->release();
  }
  if (!capture->isOpened())
    return Status(StatusCode::kCorrupt,
                  "cannot decode " + path_ + " as a video (" +
                      (options_.api == "any" ? "no OpenCV backend" : "FFmpeg") +
                      " could not open it); check it with ffprobe, or re-encode it (e.g. H.264 in .mp4)");
  // Deliver pixels as stored, like the folder: replay: one set of intrinsics for every frame.
  capture->set(cv::CAP_PROP_ORIENTATION_AUTO, 0);
  return Status::Ok();
}

Status VideoSource::DoOpen() {
  std::error_code ec;
  if (!fs::exists(path_, ec))
    return Status(StatusCode::kNotFound, "video file " + path_ + " does not exist; check the path given to video:<file>");
  if (fs::is_directory(path_, ec))
    return Status(StatusCode::kNotFound, path_ + " is a folder, not a video file; use folder:" + path_ + " for frames");
  cv::VideoCapture capture;
  VS_RETURN_IF_ERROR(OpenCapture(&capture));
  cv::Mat first;
  bool read = false;
  try {
    read = capture.read(first);
  } catch (const cv::Exception&) {
    read = false;
  }
  if (!read || first.empty())
    return Status(StatusCode::kCorrupt, path_ + " has no decodable video frames; check it with ffprobe or re-encode it");
  if (first.type() != CV_8UC3)
    return Status(StatusCode::kUnsupported, path_ + " decodes to " + std::to_string(first.channels()) +
                                                " channels; re-encode it as a colour video");
  width_ = first.cols;
  height_ = first.rows;
  file_fps_ = capture.get(cv::CAP_PROP_FPS);
  if (!std::isfinite(file_fps_) || file_fps_ < 0) file_fps_ = 0.0;
  file_frame_count_ = static_cast<int64_t>(capture.get(cv::CAP_PROP_FRAME_COUNT));
  const int fourcc = static_cast<int>(capture.get(cv::CAP_PROP_FOURCC));
  codec_.clear();
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xFF);
    if (c > ' ' && c < 127) codec_ += c;
  }
  return Status::Ok();
}

ConfigStatus VideoSource::DoConfigure(StreamConfig* config, std::string* message) {
  std::vector<std::string> changes;
  if ((config->width != 0 && config->width != width_) || (config->height != 0 && config->height != height_))
    changes.push_back("size " + std::to_string(config->width) + "x" + std::to_string(config->height) + " -> " +
                      std::to_string(width_) + "x" + std::to_string(height_) + " (the video's; a replay does not resize)");
  config->width = width_;
  config->height = height_;
  if (config->pixel_format != PixelFormat::kAny && config->pixel_format != PixelFormat::kBGR8)
    changes.push_back(std::string("pixel format ") + PixelFormatName(config->pixel_format) +
                      " -> BGR8 (a video replay delivers BGR8)");
  config->pixel_format = PixelFormat::kBGR8;
  ReplayPacing pacing;
  pacing.real_time = options_.real_time;
  pacing.timestamp_rate = file_fps_;
  pacing.timestamps_of = "the video's";
  pacing.fps = options_.fps;
  pacing.fps_in = "the video: URI";
  return ConfigureReplayPacing(config, pacing, "video:" + path_, std::move(changes), &pace_fps_, &buffer_count_,
                               message);
}

void VideoSource::Produce(ReplayChannel* channel) {
  const std::chrono::steady_clock::time_point start_time = producer_.start_time();
  const double frame_interval_s = file_fps_ > 0 ? 1.0 / file_fps_ : 1.0 / 30.0;
  double pass_offset_s = 0.0;   // timeline offset of the current loop pass
  double last_s = -1.0;         // timestamp of the previous frame
  double first_s = 0.0;
  uint64_t in_pass = 0;         // frames read in the current pass
  uint64_t k = 0;
  while (true) {
    cv::Mat buffer;
    std::shared_ptr<void> lease;
    if (!channel->AcquireBuffer(height_, width_, CV_8UC3, &buffer, &lease)) return;
    cv::Mat target = buffer;  // shares the pooled pixels: retrieve copies into them
    bool read = false;
    try {
      read = capture_.read(target);
    } catch (const cv::Exception&) {
      read = false;
    }
    if (!read || target.empty()) {
      if (options_.loop && in_pass > 0) {
        capture_.release();
        if (!OpenCapture(&capture_).ok()) break;
        pass_offset_s = last_s + frame_interval_s;
        in_pass = 0;
        continue;
      }
      break;
    }
    if (target.cols != width_ || target.rows != height_ || target.type() != CV_8UC3) {
      ++errors_;
      if (!channel->PushError(Status(StatusCode::kCorrupt,
                                     "frame " + std::to_string(k) + " of " + path_ + " is " +
                                         std::to_string(target.cols) + "x" + std::to_string(target.rows) +
                                         ", not " + std::to_string(width_) + "x" + std::to_string(height_) +
                                         "; re-encode the video at one size")))
        return;
      ++k;
      ++in_pass;
      continue;
    }
    Frame frame;
    frame.copies = 1;  // FFmpeg's converted picture -> pooled buffer
    if (target.data != buffer.data) {
      target.copyTo(buffer);
      ++frame.copies;
    }
    // Presentation time of the frame just read; some containers give none.
    double t = capture_.get(cv::CAP_PROP_POS_MSEC) / 1000.0 + pass_offset_s;
    if (!std::isfinite(t) || (last_s >= 0 && t <= last_s)) t = last_s >= 0 ? last_s + frame_interval_s : 0.0;
    if (k == 0) first_s = t;
    last_s = t;
    frame.image = buffer;
    frame.lease = std::move(lease);
    frame.sequence = k;
    frame.timestamp_ns = std::llround(t * 1e9);
    frame.source_format = codec_ == "MJPG" ? PixelFormat::kMJPEG : PixelFormat::kBGR8;
    frame.source_name = fs::path(path_).filename().string();
    if (!codec_.empty()) frame.metadata["codec"] = codec_;
    std::optional<std::chrono::steady_clock::time_point> due;
    if (options_.real_time) due = start_time + std::chrono::nanoseconds(std::llround((t - first_s) * 1e9));
    if (pace_fps_ > 0)
      due = start_time + std::chrono::nanoseconds(std::llround(static_cast<double>(k) / pace_fps_ * 1e9));
    if (due && !channel->WaitUntil(*due)) return;
    if (!channel->Push(std::move(frame))) return;
    ++k;
    ++in_pass;
  }
  channel->Finish(Status(StatusCode::kEndOfStream,
                         "video:" + path_ + ": end of the video after " + std::to_string(k) + " frames"));
}

Status VideoSource::DoStart() {
  // Reopen so that every Start replays from the first frame.
  capture_.release();
  VS_RETURN_IF_ERROR(OpenCapture(&capture_));
  producer_.Start(buffer_count_, [this](ReplayChannel* channel) { Produce(channel); });
  return Status::Ok();
}

Status VideoSource::DoNext(Frame* frame, std::chrono::milliseconds timeout) {
  return producer_.Next(frame, timeout);
}

Status VideoSource::DoStop() {
  producer_.Stop();
  capture_.release();
  return Status::Ok();
}

void VideoSource::DoClose() {
  capture_.release();
  width_ = height_ = 0;
}

Backend MakeVideoBackend() {
  Backend backend;
  backend.scheme = "video";
  backend.description = "replay of a video file through OpenCV/FFmpeg (avi, mp4, mkv, mov, ...)";
  backend.capabilities = kCapReplay;
  backend.built = true;
  backend.create = [](const std::string& location) -> StatusOr<std::unique_ptr<FrameSource>> {
    std::string path;
    StatusOr<VideoSourceOptions> options = ParseVideoLocation(location, &path);
    if (!options.ok()) return options.status();
    return std::unique_ptr<FrameSource>(new VideoSource(path, *options));
  };
  return backend;
}

}  // namespace viewsphere
