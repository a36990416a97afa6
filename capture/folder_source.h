// folder:<dir> — replays a recorded frame folder, and the producer/consumer
// hand-off (ReplayChannel) shared with the video: source.
//
// Files: jpg, jpeg, png, tif, tiff, bmp, ppm, pgm (extension case-insensitive;
// names starting with '.' are skipped), replayed in natural name order
// (frame_2 before frame_10). Pixels are delivered as stored: EXIF orientation is
// not applied, so every frame shares one set of intrinsics.
//
// Manifest (optional): `frames.json` in the folder (FolderSourceOptions::manifest)
//   [{"file": "frame_0001.jpg", "timestamp_s": 0.000},
//    {"file": "frame_0002.jpg", "timestamp_s": 0.033}, ...]
// With a manifest, exactly the listed files are replayed, in the listed order;
// "file" is relative to the folder (or absolute), timestamps must not decrease,
// and Frame::timestamp_ns comes from "timestamp_s".
// Without one: timestamp_ns = index / fps with a fixed fps, otherwise the
// steady-clock time at which the frame was decoded.
//
// URI query (after '?', joined by '&'; the rules are capture/uri.h's):
//   fps=<double>        fixed replay rate; 0 (default) = as fast as the app takes frames
//   realtime=0|1        pace by the manifest's timestamps (needs a manifest)
//   loop=0|1            start again at the first file instead of ending
//   manifest=<name>     manifest file name in the folder ("" = ignore manifests)
//   max_pixels=<int>    largest image (width*height) decoded; larger headers are corrupt
// e.g. `folder:/data/walk?fps=5&loop=0`.
//
// Per-file errors do not end the stream: Next() returns that file's Status
// (kCorrupt for an empty, truncated, undecodable or oversized file;
// kInvalidArgument for a frame whose size differs from the first good image's;
// kIoError when it cannot be read), naming the file, and the following call
// continues with the next file. After the last file Next() returns kEndOfStream.
// Frames are decoded by a producer thread straight into pooled buffers (no
// copy), at most StreamConfig::buffer_count ahead of the app; a replay never
// drops frames, the producer waits for the app instead.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/frame_queue.h"
#include "capture/frame_source.h"
#include "capture/uri.h"
#include "capture/status.h"

namespace viewsphere {

struct FolderSourceOptions {
  // Fixed replay rate in frames per second; 0 = as fast as the app takes frames.
  double fps = 0.0;
  // Pace frames by the manifest's timestamps; needs a manifest, excludes fps.
  bool real_time = false;
  // After the last file start again at the first instead of ending the stream.
  bool loop = false;
  // Manifest file name inside the folder, used when present; empty = name order only.
  std::string manifest = "frames.json";
  // Images whose header claims more pixels than this are reported corrupt
  // before any decoding, so a damaged header cannot exhaust memory.
  int64_t max_pixels = 120'000'000;

  Status Check() const;
};

// Parses "1/0/true/false/yes/no/on/off"; nullopt otherwise.
std::optional<bool> ParseReplayBool(const std::string& text);

// Reads one of the pacing keys folder: and video: share (fps, realtime, loop)
// into `options` (FolderSourceOptions or VideoSourceOptions); false when
// `param` is another key, a Status naming the URI when its value is bad.
template <typename ReplayOptions>
StatusOr<bool> ParseReplayPacingParam(const UriLocation& uri, const UriParam& param, ReplayOptions* options) {
  if (param.key == "fps") {
    StatusOr<double> fps = ParseUriDouble(uri, param);
    if (!fps.ok()) return fps.status();
    options->fps = *fps;
    return true;
  }
  if (param.key == "realtime" || param.key == "loop") {
    std::optional<bool> b = ParseReplayBool(param.value);
    if (!b)
      return Status(StatusCode::kInvalidArgument,
                    param.key + "=" + param.value + " in '" + uri.uri() + "' must be 0 or 1");
    (param.key == "loop" ? options->loop : options->real_time) = *b;
    return true;
  }
  return false;
}

// Parses the part of a folder: URI after the scheme ("/path/dir?fps=5&loop=0").
StatusOr<FolderSourceOptions> ParseFolderLocation(const std::string& location, std::string* dir);

// True for the file extensions a folder replay reads (jpg, jpeg, png, tif,
// tiff, bmp, ppm, pgm; any case).
bool HasImageExtension(const std::string& path);

// Natural order: digit runs compare by value, so "frame_2" < "frame_10".
bool NaturalLess(const std::string& a, const std::string& b);

// Geometry read from an image file's header without decoding its pixels.
struct ImageHeader {
  int64_t width = 0;
  int64_t height = 0;
  std::string format;  // "jpeg", "png", "tiff", "bmp", "pnm"
};
// Reads and sanity-checks the header of an encoded image; detects truncated
// JPEG (no end-of-image marker), PNG (no IEND chunk), BMP and binary PNM files.
// kCorrupt naming `name` for anything that is not a complete image.
StatusOr<ImageHeader> ProbeImageHeader(const std::vector<uint8_t>& encoded, const std::string& name);

// Decodes `encoded` (cv::imdecode `flags`) straight into the pixels of
// `target` (continuous) when the decoded geometry matches it — no copy — and
// into new memory otherwise; the result's data tells which. Empty when the
// data does not decode; `error` then holds OpenCV's exception text, if any.
cv::Mat DecodeImageInto(const uint8_t* encoded, size_t size, int flags, const cv::Mat& target, std::string* error);

// Producer/consumer hand-off of a replay: the producer thread decodes into
// buffers of a BufferPool (`buffer_count` of them) and pushes them into a
// FrameQueue; Pop() hands them to the app thread. Unlike a live camera the
// producer never drops: it blocks while every buffer is leased or the queue is
// full. Per-file errors travel in order with the frames.
class ReplayChannel {
 public:
  explicit ReplayChannel(int buffer_count);
  ~ReplayChannel();
  ReplayChannel(const ReplayChannel&) = delete;
  ReplayChannel& operator=(const ReplayChannel&) = delete;

  // Producer side. Each blocks as described and returns false once Cancel() was called.
  bool AcquireBuffer(int rows, int cols, int type, cv::Mat* buffer, std::shared_ptr<void>* lease);
  bool Push(Frame frame);
  bool PushError(const Status& status);
  // Waits until `deadline` (pacing); false when cancelled first.
  bool WaitUntil(std::chrono::steady_clock::time_point deadline);
  // Ends the stream: Pop returns `status` (kEndOfStream) once the queue drains.
  void Finish(const Status& status);
  bool cancelled() const;

  // Consumer side: the next frame or per-file error, kTimeout when none came.
  Status Pop(Frame* frame, std::chrono::milliseconds timeout);
  // Wakes and stops the producer; leased buffers stay valid for their holders.
  void Cancel();

 private:
  bool WaitForQueueSlot();

  // Shared with the buffer leases, which may outlive the channel.
  struct Signal {
    std::mutex mutex;
    std::condition_variable cv;
    bool cancelled = false;
    size_t queued = 0;  // items pushed and not yet popped
  };
  std::shared_ptr<Signal> signal_;
  std::shared_ptr<BufferPool> pool_;
  FrameQueue queue_;
  size_t capacity_;
};

// A replay's producer thread and its channel, shared by the folder: and
// video: replays: Start runs `produce` on its own thread, Next hands its
// frames to the app thread, Stop cancels the channel and joins the thread.
class ReplayProducer {
 public:
  ReplayProducer() = default;
  ~ReplayProducer() { Stop(); }
  ReplayProducer(const ReplayProducer&) = delete;
  ReplayProducer& operator=(const ReplayProducer&) = delete;

  // A fresh channel of `buffer_count` pooled buffers and the thread.
  void Start(int buffer_count, std::function<void(ReplayChannel* channel)> produce);
  // The next frame or per-file error (counted in delivered() when a frame).
  Status Next(Frame* frame, std::chrono::milliseconds timeout);
  // No-op when not started.
  void Stop();
  // When Start was called: pacing deadlines count from here.
  std::chrono::steady_clock::time_point start_time() const { return start_time_; }
  uint64_t delivered() const { return delivered_.load(); }

 private:
  std::unique_ptr<ReplayChannel> channel_;
  std::thread thread_;
  std::chrono::steady_clock::time_point start_time_;
  std::atomic<uint64_t> delivered_{0};
};

// How a replay is paced, for ConfigureReplayPacing.
struct ReplayPacing {
  bool real_time = false;       // realtime=1: by the frames' own timestamps ...
  double timestamp_rate = 0.0;  // ... whose mean rate Configure reports
  std::string timestamps_of;    // "the manifest's", "the video's"
  double fps = 0.0;             // fps= (0 = as fast as the app takes frames, or the config's rate)
  std::string fps_in;           // "the folder: URI", "the video: URI"
};

// The part of Configure both replays share: the frame rate by `pacing`, whole
// frames (no ROI), the buffer count. Appends what it adjusted to `changes`;
// returns kAdjusted with "`uri`: change; change" in `message` when anything
// was, else kValid. *pace_fps is the fixed rate the producer keeps (0 = none).
ConfigStatus ConfigureReplayPacing(StreamConfig* config, const ReplayPacing& pacing, const std::string& uri,
                                   std::vector<std::string> changes, double* pace_fps, int* buffer_count,
                                   std::string* message);

class FolderSource final : public FrameSource {
 public:
  FolderSource(std::string dir, FolderSourceOptions options);
  ~FolderSource() override;

  SourceInfo Info() const override;
  SourceStats Stats() const override;
  std::vector<ControlInfo> ListControls() const override;
  StatusOr<ControlValue> GetControl(ControlId id) const override;

  // Paths in replay order (valid after Open).
  std::vector<std::string> files() const;
  // Files decoded by the producer since Start (read-ahead diagnostics).
  uint64_t decoded_count() const { return decoded_.load(); }

 protected:
  Status DoOpen() override;
  ConfigStatus DoConfigure(StreamConfig* config, std::string* message) override;
  Status DoStart() override;
  Status DoNext(Frame* frame, std::chrono::milliseconds timeout) override;
  Status DoStop() override;
  void DoClose() override;

 private:
  struct Item {
    std::string path;
    std::string name;                  // file name, for Frame::source_name and messages
    std::optional<double> timestamp_s;  // from the manifest
  };
  Status LoadManifest(const std::string& manifest_path);
  // Reads, checks and decodes `item` into a pooled buffer of `channel`.
  Status LoadFrame(const Item& item, ReplayChannel* channel, Frame* frame);
  void Produce(ReplayChannel* channel);

  const std::string dir_;
  const FolderSourceOptions options_;
  std::vector<Item> items_;
  bool has_manifest_ = false;
  // Geometry of the first good image, fixed at Open.
  int width_ = 0;
  int height_ = 0;
  bool natural_gray_ = false;  // the first good image is single-channel
  bool gray_ = false;          // frames are delivered as Mono8 (else BGR8)
  std::string first_good_name_;
  double pace_fps_ = 0.0;  // effective fixed rate after Configure
  int buffer_count_ = 4;

  ReplayProducer producer_;
  std::atomic<uint64_t> decoded_{0};
  std::atomic<uint64_t> bad_files_{0};
};

}  // namespace viewsphere
