// video:<file> — replays any video OpenCV's FFmpeg backend reads (avi, mp4, mkv,
// mov, ...). A producer thread decodes ahead into pooled buffers (see
// ReplayChannel in folder_source.h); frames are BGR8, one copy each (from
// FFmpeg's converted picture into the pooled buffer); Frame::timestamp_ns is
// the frame's presentation time (CAP_PROP_POS_MSEC); after the last frame Next()
// returns kEndOfStream.
//
// URI query (after '?', joined by '&'):
//   fps=<double>      fixed replay rate; 0 (default) = as fast as the app takes frames
//   realtime=0|1      pace by the frames' timestamps (the file's own rate)
//   loop=0|1          start again at the first frame instead of ending
//   api=ffmpeg|any    OpenCV backend: FFmpeg only (default) or any that opens the file
// e.g. `video:/data/walk.mp4?realtime=1`.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>

#include <opencv2/videoio.hpp>

#include "capture/folder_source.h"
#include "capture/frame_source.h"

namespace viewsphere {

struct VideoSourceOptions {
  // Fixed replay rate in frames per second; 0 = as fast as the app takes frames.
  double fps = 0.0;
  // Pace frames by their timestamps in the file; excludes fps.
  bool real_time = false;
  // After the last frame start again at the first instead of ending the stream.
  bool loop = false;
  // "ffmpeg": cv::CAP_FFMPEG only; "any": fall back to whatever OpenCV backend opens it.
  std::string api = "ffmpeg";

  Status Check() const;
};

// Parses the part of a video: URI after the scheme ("/data/walk.mp4?realtime=1").
StatusOr<VideoSourceOptions> ParseVideoLocation(const std::string& location, std::string* path);

class VideoSource final : public FrameSource {
 public:
  VideoSource(std::string path, VideoSourceOptions options);
  ~VideoSource() override;

  SourceInfo Info() const override;
  SourceStats Stats() const override;
  std::vector<ControlInfo> ListControls() const override;
  StatusOr<ControlValue> GetControl(ControlId id) const override;

  // The file's frame rate and frame count as its container reports them (after Open).
  double file_fps() const { return file_fps_; }
  int64_t file_frame_count() const { return file_frame_count_; }

 protected:
  Status DoOpen() override;
  ConfigStatus DoConfigure(StreamConfig* config, std::string* message) override;
  Status DoStart() override;
  Status DoNext(Frame* frame, std::chrono::milliseconds timeout) override;
  Status DoStop() override;
  void DoClose() override;

 private:
  Status OpenCapture(cv::VideoCapture* capture) const;
  void Produce(ReplayChannel* channel);

  const std::string path_;
  const VideoSourceOptions options_;
  int width_ = 0;
  int height_ = 0;
  double file_fps_ = 0.0;
  int64_t file_frame_count_ = 0;
  std::string codec_;  // FourCC as the container reports it
  double pace_fps_ = 0.0;
  int buffer_count_ = 4;

  cv::VideoCapture capture_;  // used by the producer thread only while streaming
  ReplayProducer producer_;
  std::atomic<uint64_t> errors_{0};
};

}  // namespace viewsphere
