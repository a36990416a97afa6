#include "capture/folder_source.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>

#include <exiv2/exiv2.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/exif.h"
#include "capture/image_header.h"
#include "capture/source_registry.h"
#include "capture/uri.h"

namespace viewsphere {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------
// URI helpers

std::optional<bool> ParseReplayBool(const std::string& text) {
  std::string lower;
  for (char c : text) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower == "1" || lower == "true" || lower == "yes" || lower == "on") return true;
  if (lower == "0" || lower == "false" || lower == "no" || lower == "off") return false;
  return std::nullopt;
}

namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

Status FolderSourceOptions::Check() const {
  if (!std::isfinite(fps) || fps < 0.0 || fps > 10000.0)
    return Status(StatusCode::kInvalidArgument, "folder replay fps must be in [0, 10000] (0 = as fast as possible)");
  if (real_time && fps > 0.0)
    return Status(StatusCode::kInvalidArgument,
                  "realtime=1 paces the replay by the manifest timestamps; do not also set fps");
  if (max_pixels <= 0) return Status(StatusCode::kInvalidArgument, "max_pixels must be > 0");
  return Status::Ok();
}

StatusOr<FolderSourceOptions> ParseFolderLocation(const std::string& location, std::string* dir) {
  StatusOr<UriLocation> uri = ParseUriLocation("folder", location);
  if (!uri.ok()) return uri.status();
  *dir = uri->path;
  if (dir->empty())
    return Status(StatusCode::kInvalidArgument, "folder: needs a directory, e.g. folder:/data/walk?fps=5");
  VS_RETURN_IF_ERROR(uri->RejectUnknownKeys({"fps", "realtime", "loop", "manifest", "max_pixels"}));
  FolderSourceOptions options;
  for (const UriParam& param : uri->params) {
    const std::string& key = param.key;
    const std::string& value = param.value;
    StatusOr<bool> pacing = ParseReplayPacingParam(*uri, param, &options);
    if (!pacing.ok()) return pacing.status();
    if (*pacing) continue;
    if (key == "manifest") {
      options.manifest = value;
    } else if (key == "max_pixels") {
      StatusOr<int64_t> n = ParseUriInt(*uri, param);
      if (!n.ok()) return n.status();
      options.max_pixels = *n;
    }
  }
  VS_RETURN_IF_ERROR(options.Check());
  return options;
}

bool NaturalLess(const std::string& a, const std::string& b) {
  auto is_digit = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; };
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (is_digit(a[i]) && is_digit(b[j])) {
      size_t ia = i, jb = j;
      while (ia < a.size() && a[ia] == '0') ++ia;  // leading zeros do not change the value
      while (jb < b.size() && b[jb] == '0') ++jb;
      size_t ie = ia, je = jb;
      while (ie < a.size() && is_digit(a[ie])) ++ie;
      while (je < b.size() && is_digit(b[je])) ++je;
      if (ie - ia != je - jb) return ie - ia < je - jb;
      const int cmp = a.compare(ia, ie - ia, b, jb, je - jb);
      if (cmp != 0) return cmp < 0;
      i = ie;
      j = je;
    } else {
      const char ca = static_cast<char>(std::tolower(static_cast<unsigned char>(a[i])));
      const char cb = static_cast<char>(std::tolower(static_cast<unsigned char>(b[j])));
      if (ca != cb) return ca < cb;
      ++i;
      ++j;
    }
  }
  if (i < a.size() || j < b.size()) return j < b.size() && i == a.size();
  return a < b;  // naturally equal ("f01" vs "f1"): any consistent order
}

// ---------------------------------------------------------------------------
// Header probing

namespace {

Status CorruptFile(const std::string& name, const std::string& what) {
  return Status(StatusCode::kCorrupt, name + " " + what + "; remove or replace it");
}

uint32_t Be32(const std::vector<uint8_t>& b, size_t pos) {
  return (uint32_t{b[pos]} << 24) | (uint32_t{b[pos + 1]} << 16) | (uint32_t{b[pos + 2]} << 8) | b[pos + 3];
}
uint32_t Le16(const std::vector<uint8_t>& b, size_t pos) { return uint32_t{b[pos]} | (uint32_t{b[pos + 1]} << 8); }
uint32_t Le32(const std::vector<uint8_t>& b, size_t pos) {
  return uint32_t{b[pos]} | (uint32_t{b[pos + 1]} << 8) | (uint32_t{b[pos + 2]} << 16) | (uint32_t{b[pos + 3]} << 24);
}

StatusOr<ImageHeader> ProbeJpeg(const std::vector<uint8_t>& b, const std::string& name) {
  const JpegWalk walk = WalkJpeg(b, JpegWalkEnd::kEndOfImage);
  const JpegHeader& jpeg = walk.header;
  if (jpeg.has_frame_header && (jpeg.width == 0 || jpeg.height == 0))
    return CorruptFile(name, "declares a zero image size");
  switch (walk.defect) {
    case JpegDefect::kNone: break;
    case JpegDefect::kTruncated:
      return CorruptFile(name,
                         "is truncated (its JPEG data ends before the end-of-image marker: the copy or recording "
                         "was cut short)");
    case JpegDefect::kNoMarker:
      return CorruptFile(name, "has damaged JPEG structure (no marker at byte " + std::to_string(walk.offset) + ")");
    case JpegDefect::kBadLength: return CorruptFile(name, "has damaged JPEG structure (segment length < 2)");
    case JpegDefect::kBadFrameHeader: return CorruptFile(name, "has a damaged JPEG frame header");
    case JpegDefect::kScanBeforeFrame: return CorruptFile(name, "has image data before its JPEG frame header");
    case JpegDefect::kNoFrameHeader: return CorruptFile(name, "has no JPEG frame header (no image data)");
    case JpegDefect::kNotJpeg: return CorruptFile(name, "is not a JPEG (" + walk.message + ")");
  }
  ImageHeader header;
  header.format = "jpeg";
  header.width = jpeg.width;
  header.height = jpeg.height;
  return header;
}

StatusOr<ImageHeader> ProbePng(const std::vector<uint8_t>& b, const std::string& name) {
  const Status truncated =
      CorruptFile(name, "is truncated (its PNG data ends before the IEND chunk: the copy was cut short)");
  const size_t n = b.size();
  ImageHeader header;
  header.format = "png";
  size_t pos = 8;
  bool first = true;
  while (true) {
    if (pos + 8 > n) return truncated;
    const uint64_t length = Be32(b, pos);
    const std::string type(reinterpret_cast<const char*>(b.data() + pos + 4), 4);
    if (length > n - pos - 8 || n - pos - 8 - length < 4) return truncated;
    if (first) {
      if (type != "IHDR" || length < 13) return CorruptFile(name, "is not a valid PNG (no IHDR header chunk)");
      header.width = Be32(b, pos + 8);
      header.height = Be32(b, pos + 12);
      if (header.width == 0 || header.height == 0) return CorruptFile(name, "declares a zero image size");
      first = false;
    }
    if (type == "IEND") return header;
    pos += 12 + length;
  }
}

StatusOr<ImageHeader> ProbeTiff(const std::vector<uint8_t>& b, const std::string& name) {
  static const bool quiet = [] {
    Exiv2::LogMsg::setLevel(Exiv2::LogMsg::mute);
    return true;
  }();
  (void)quiet;
  ImageHeader header;
  header.format = "tiff";
  try {
    Exiv2::Image::AutoPtr image = Exiv2::ImageFactory::open(b.data(), static_cast<long>(b.size()));
    image->readMetadata();
    header.width = image->pixelWidth();
    header.height = image->pixelHeight();
  } catch (const Exiv2::AnyError& e) {
    return CorruptFile(name, std::string("is not a readable TIFF (") + e.what() + ")");
  }
  if (header.width <= 0 || header.height <= 0) return CorruptFile(name, "is a TIFF without image dimensions");
  return header;
}

StatusOr<ImageHeader> ProbeBmp(const std::vector<uint8_t>& b, const std::string& name) {
  const size_t n = b.size();
  if (n < 26) return CorruptFile(name, "is truncated (shorter than a BMP header)");
  ImageHeader header;
  header.format = "bmp";
  const uint32_t data_offset = Le32(b, 10);
  const uint32_t dib_size = Le32(b, 14);
  uint32_t bits = 0, compression = 0;
  if (dib_size == 12) {
    header.width = Le16(b, 18);
    header.height = Le16(b, 20);
    bits = Le16(b, 24);
  } else if (dib_size >= 40 && n >= 34) {
    header.width = static_cast<int32_t>(Le32(b, 18));
    header.height = std::llabs(static_cast<int32_t>(Le32(b, 22)));  // negative: top-down rows
    bits = Le16(b, 28);
    compression = Le32(b, 30);
  } else {
    return CorruptFile(name, "is not a valid BMP (unknown header size " + std::to_string(dib_size) + ")");
  }
  if (header.width <= 0 || header.height <= 0) return CorruptFile(name, "declares a zero or negative image size");
  if (data_offset > n) return CorruptFile(name, "is truncated (pixel data starts past the end of the file)");
  if (compression == 0 || compression == 3) {  // uncompressed rows: the size is known
    const uint64_t row = (static_cast<uint64_t>(bits) * static_cast<uint64_t>(header.width) + 31) / 32 * 4;
    if (data_offset + row * static_cast<uint64_t>(header.height) > n)
      return CorruptFile(name, "is truncated (fewer pixel rows than its BMP header declares)");
  }
  return header;
}

StatusOr<ImageHeader> ProbePnm(const std::vector<uint8_t>& b, const std::string& name) {
  const size_t n = b.size();
  const char kind = static_cast<char>(b[1]);
  size_t pos = 2;
  auto next_number = [&](int64_t* out) {
    while (pos < n) {  // whitespace and comments
      if (b[pos] == '#') {
        while (pos < n && b[pos] != '\n') ++pos;
      } else if (std::isspace(b[pos])) {
        ++pos;
      } else {
        break;
      }
    }
    if (pos >= n || !std::isdigit(b[pos])) return false;
    // Every digit belongs to this number (image_header_fuzz: a 100-digit
    // width once left digits behind as the height, and the pixel count
    // overflowed); past kTooBig the value stays kTooBig.
    constexpr int64_t kTooBig = int64_t{1} << 40;
    int64_t value = 0;
    for (; pos < n && std::isdigit(b[pos]); ++pos) value = std::min(kTooBig, value * 10 + (b[pos] - '0'));
    *out = value;
    return true;
  };
  ImageHeader header;
  header.format = "pnm";
  int64_t max_value = 1;
  if (!next_number(&header.width) || !next_number(&header.height))
    return CorruptFile(name, "is not a valid PNM image (no width and height in its header)");
  if (kind != '1' && kind != '4' && !next_number(&max_value))
    return CorruptFile(name, "is not a valid PNM image (no maximum value in its header)");
  if (header.width <= 0 || header.height <= 0 || max_value <= 0 || max_value > 65535)
    return CorruptFile(name, "has an invalid PNM header");
  // Sides beyond any camera's; below this the byte counts fit in 64 bits.
  constexpr int64_t kMaxSide = int64_t{1} << 24;
  if (header.width > kMaxSide || header.height > kMaxSide)
    return CorruptFile(name, "declares a PNM image of more than 16777216 pixels on a side");
  if (kind == '4' || kind == '5' || kind == '6') {
    ++pos;  // the single whitespace byte before the binary data
    const int64_t bytes = max_value > 255 ? 2 : 1;
    int64_t expected = 0;
    if (kind == '4') expected = (header.width + 7) / 8 * header.height;
    if (kind == '5') expected = header.width * header.height * bytes;
    if (kind == '6') expected = header.width * header.height * 3 * bytes;
    if (pos > n || static_cast<int64_t>(n - pos) < expected)
      return CorruptFile(name, "is truncated (fewer pixels than its PNM header declares)");
  }
  return header;
}

// Reads a whole file; kIoError names it. Files over `max_bytes` are refused
// unread (kCorrupt), so a stray multi-gigabyte file cannot exhaust memory.
Status ReadFileBytes(const std::string& path, std::vector<uint8_t>* bytes,
                     uint64_t max_bytes = std::numeric_limits<uint64_t>::max()) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (!file)
    return Status(StatusCode::kIoError,
                  "cannot open " + path + ": " + std::strerror(errno) + "; check that it exists and is readable");
  bytes->clear();
  std::fseek(file, 0, SEEK_END);
  const long size = std::ftell(file);
  std::fseek(file, 0, SEEK_SET);
  if (size < 0) {
    std::fclose(file);
    return Status(StatusCode::kIoError, "cannot read " + path + ": " + std::strerror(errno));
  }
  if (static_cast<uint64_t>(size) > max_bytes) {
    std::fclose(file);
    return Status(StatusCode::kCorrupt, path + " is " + std::to_string(size >> 20) +
                                            " MiB, more than any image within max_pixels could take; remove or "
                                            "replace it (or raise max_pixels= in the folder: URI)");
  }
  bytes->resize(static_cast<size_t>(size));
  const size_t got = size > 0 ? std::fread(bytes->data(), 1, bytes->size(), file) : 0;
  const bool failed = std::ferror(file) != 0;
  std::fclose(file);
  if (failed || got != bytes->size())
    return Status(StatusCode::kIoError, "cannot read " + path + " (short read); check the disk");
  return Status::Ok();
}

// Largest plausible file for an image within `max_pixels`: 16-bit RGBA
// uncompressed, plus room for metadata and trailers.
uint64_t MaxFileBytes(int64_t max_pixels) { return static_cast<uint64_t>(max_pixels) * 8 + (16u << 20); }

// Probes and applies the pixel limit.
StatusOr<ImageHeader> CheckedHeader(const std::vector<uint8_t>& bytes, const std::string& name, int64_t max_pixels) {
  StatusOr<ImageHeader> header = ProbeImageHeader(bytes, name);
  if (!header.ok()) return header;
  const int64_t pixels = header->width * header->height;
  if (pixels > max_pixels) {
    char what[200];
    std::snprintf(what, sizeof(what), "claims %lldx%lld pixels (%.0f MP), more than max_pixels (%.0f MP)",
                  static_cast<long long>(header->width), static_cast<long long>(header->height), pixels / 1e6,
                  max_pixels / 1e6);
    return Status(StatusCode::kCorrupt, name + " " + what +
                                            "; remove or replace it (or raise max_pixels= in the folder: URI if "
                                            "it really is that large)");
  }
  return header;
}

bool CarriesExif(const std::string& format) { return format == "jpeg" || format == "png" || format == "tiff"; }

constexpr char kStatusCodeKey[] = "replay.status_code";
constexpr char kStatusMessageKey[] = "replay.status_message";

// Hands out the memory of one existing continuous Mat to Mat::create() when
// the geometry matches, so a decoder writes into it; anything else comes from
// OpenCV's standard allocator. Unlike decoding into a pre-sized Mat, a decoder
// that fails before allocating leaves the result empty, not stale.
class BorrowingAllocator final : public cv::MatAllocator {
 public:
  explicit BorrowingAllocator(const cv::Mat& target) : target_(target) {}

  cv::UMatData* allocate(int dims, const int* sizes, int type, void* data, size_t* step, cv::AccessFlag flags,
                         cv::UMatUsageFlags usage) const override {
    if (data == nullptr && dims == 2 && target_.isContinuous() && sizes[0] == target_.rows &&
        sizes[1] == target_.cols && type == target_.type()) {
      step[1] = target_.elemSize();
      step[0] = target_.elemSize() * static_cast<size_t>(target_.cols);
      cv::UMatData* u = new cv::UMatData(this);
      u->data = u->origdata = target_.data;
      u->size = step[0] * static_cast<size_t>(target_.rows);
      u->flags |= cv::UMatData::USER_ALLOCATED;  // owned by `target_`: never freed here
      return u;
    }
    return cv::Mat::getStdAllocator()->allocate(dims, sizes, type, data, step, flags, usage);
  }
  bool allocate(cv::UMatData*, cv::AccessFlag, cv::UMatUsageFlags) const override { return false; }
  void deallocate(cv::UMatData* u) const override { delete u; }

 private:
  const cv::Mat& target_;
};

}  // namespace

cv::Mat DecodeImageInto(const uint8_t* encoded, size_t size, int flags, const cv::Mat& target, std::string* error) {
  BorrowingAllocator allocator(target);
  cv::Mat decoded;
  decoded.allocator = &allocator;
  try {
    const cv::Mat bytes(1, static_cast<int>(size), CV_8UC1, const_cast<uint8_t*>(encoded));
    cv::imdecode(bytes, flags, &decoded);
  } catch (const cv::Exception& e) {
    if (error) *error = e.what();
    decoded.release();
  }
  if (decoded.empty()) return cv::Mat();
  if (decoded.data == target.data) return target;  // in place: hand back the owner's header
  cv::Mat owned = decoded;  // standard memory; drop the borrowed allocator pointer
  owned.allocator = nullptr;
  return owned;
}

StatusOr<ImageHeader> ProbeImageHeader(const std::vector<uint8_t>& b, const std::string& name) {
  if (b.empty()) return CorruptFile(name, "is empty (0 bytes)");
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return ProbeJpeg(b, name);
  if (b.size() >= 8 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0) return ProbePng(b, name);
  if (b.size() >= 4 && (std::memcmp(b.data(), "II*\0", 4) == 0 || std::memcmp(b.data(), "MM\0*", 4) == 0))
    return ProbeTiff(b, name);
  if (b.size() >= 2 && b[0] == 'B' && b[1] == 'M') return ProbeBmp(b, name);
  if (b.size() >= 3 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6' && std::isspace(b[2])) return ProbePnm(b, name);
  return CorruptFile(name, "is not a JPEG, PNG, TIFF, BMP or PNM image (unknown file signature)");
}

// ---------------------------------------------------------------------------
// ReplayChannel

ReplayChannel::ReplayChannel(int buffer_count)
    : signal_(std::make_shared<Signal>()),
      pool_(BufferPool::Create(buffer_count)),
      queue_(static_cast<size_t>(buffer_count)),
      capacity_(static_cast<size_t>(buffer_count)) {
  VS_CHECK(buffer_count >= 1);
}

ReplayChannel::~ReplayChannel() { Cancel(); }

bool ReplayChannel::AcquireBuffer(int rows, int cols, int type, cv::Mat* buffer, std::shared_ptr<void>* lease) {
  std::shared_ptr<void> pool_lease;
  {
    std::unique_lock<std::mutex> lock(signal_->mutex);
    while (!signal_->cancelled && !pool_->Acquire(rows, cols, type, buffer, &pool_lease)) signal_->cv.wait(lock);
    if (signal_->cancelled) return false;
  }
  // Wake the producer when the app lets go of this buffer.
  std::shared_ptr<Signal> signal = signal_;
  *lease = std::shared_ptr<void>(nullptr, [inner = std::move(pool_lease), signal](void*) mutable {
    inner.reset();
    { std::lock_guard<std::mutex> lock(signal->mutex); }
    signal->cv.notify_all();
  });
  return true;
}

bool ReplayChannel::WaitForQueueSlot() {
  std::unique_lock<std::mutex> lock(signal_->mutex);
  signal_->cv.wait(lock, [this] { return signal_->cancelled || signal_->queued < capacity_; });
  if (signal_->cancelled) return false;
  ++signal_->queued;
  return true;
}

bool ReplayChannel::Push(Frame frame) {
  if (!WaitForQueueSlot()) return false;
  const bool pushed = queue_.Push(std::move(frame));
  VS_CHECK_MSG(pushed, "replay queue overflow despite the slot count");
  return true;
}

bool ReplayChannel::PushError(const Status& status) {
  Frame marker;
  marker.metadata[kStatusCodeKey] = std::to_string(static_cast<int>(status.code()));
  marker.metadata[kStatusMessageKey] = status.message();
  return Push(std::move(marker));
}

bool ReplayChannel::WaitUntil(std::chrono::steady_clock::time_point deadline) {
  std::unique_lock<std::mutex> lock(signal_->mutex);
  signal_->cv.wait_until(lock, deadline, [this] { return signal_->cancelled; });
  return !signal_->cancelled;
}

void ReplayChannel::Finish(const Status& status) { queue_.Fail(status); }

bool ReplayChannel::cancelled() const {
  std::lock_guard<std::mutex> lock(signal_->mutex);
  return signal_->cancelled;
}

Status ReplayChannel::Pop(Frame* frame, std::chrono::milliseconds timeout) {
  Status status = queue_.Pop(frame, timeout);
  if (!status.ok()) return status;
  {
    std::lock_guard<std::mutex> lock(signal_->mutex);
    --signal_->queued;
  }
  signal_->cv.notify_all();
  if (frame->image.empty()) {
    auto code = frame->metadata.find(kStatusCodeKey);
    if (code != frame->metadata.end()) {
      Status error(static_cast<StatusCode>(std::stoi(code->second)), frame->metadata[kStatusMessageKey]);
      *frame = Frame();
      return error;
    }
  }
  return Status::Ok();
}

void ReplayChannel::Cancel() {
  {
    std::lock_guard<std::mutex> lock(signal_->mutex);
    signal_->cancelled = true;
  }
  signal_->cv.notify_all();
  queue_.Fail(Status(StatusCode::kCancelled, "replay stopped"));
}

void ReplayProducer::Start(int buffer_count, std::function<void(ReplayChannel* channel)> produce) {
  Stop();
  channel_ = std::make_unique<ReplayChannel>(buffer_count);
  start_time_ = std::chrono::steady_clock::now();
  thread_ = std::thread([channel = channel_.get(), produce = std::move(produce)] { produce(channel); });
}

Status ReplayProducer::Next(Frame* frame, std::chrono::milliseconds timeout) {
  VS_CHECK(channel_ != nullptr);
  Status status = channel_->Pop(frame, timeout);
  if (status.ok()) ++delivered_;
  return status;
}

void ReplayProducer::Stop() {
  if (channel_) channel_->Cancel();
  if (thread_.joinable()) thread_.join();
  channel_.reset();
}

ConfigStatus ConfigureReplayPacing(StreamConfig* config, const ReplayPacing& pacing, const std::string& uri,
                                   std::vector<std::string> changes, double* pace_fps, int* buffer_count,
                                   std::string* message) {
  if (pacing.real_time) {
    if (config->frame_rate > 0 && config->frame_rate != pacing.timestamp_rate)
      changes.push_back("frame rate -> " + pacing.timestamps_of + " timestamps (realtime=1)");
    config->frame_rate = pacing.timestamp_rate;
    *pace_fps = 0.0;
  } else if (pacing.fps > 0) {
    if (config->frame_rate > 0 && config->frame_rate != pacing.fps)
      changes.push_back("frame rate -> " + std::to_string(pacing.fps) + " fps (fps= in " + pacing.fps_in + ")");
    config->frame_rate = pacing.fps;
    *pace_fps = pacing.fps;
  } else {
    *pace_fps = config->frame_rate;  // 0 = as fast as the app takes frames
  }
  if (config->offset_x != 0 || config->offset_y != 0) {
    changes.push_back("ROI offset -> 0 (a replay delivers whole frames)");
    config->offset_x = config->offset_y = 0;
  }
  *buffer_count = config->buffer_count;
  if (changes.empty()) return ConfigStatus::kValid;
  std::string joined;
  for (const std::string& change : changes) joined += (joined.empty() ? "" : "; ") + change;
  *message = uri + ": " + joined;
  return ConfigStatus::kAdjusted;
}

// ---------------------------------------------------------------------------
// FolderSource

bool HasImageExtension(const std::string& path) {
  static const std::set<std::string> kExtensions = {".jpg", ".jpeg", ".png", ".tif", ".tiff",
                                                    ".bmp", ".ppm", ".pgm"};
  return kExtensions.count(Lower(fs::path(path).extension().string())) > 0;
}

FolderSource::FolderSource(std::string dir, FolderSourceOptions options)
    : dir_(std::move(dir)), options_(std::move(options)) {
  VS_CHECK(options_.Check().ok());
}

FolderSource::~FolderSource() { Close(); }

SourceInfo FolderSource::Info() const {
  SourceInfo info;
  info.uri = "folder:" + dir_;
  info.backend = "folder";
  info.model = fs::path(dir_).lexically_normal().filename().string();
  if (info.model.empty()) info.model = fs::path(dir_).lexically_normal().parent_path().filename().string();
  return info;
}

SourceStats FolderSource::Stats() const {
  SourceStats stats;
  stats.delivered = producer_.delivered();
  stats.errors = bad_files_.load();
  return stats;
}

std::vector<ControlInfo> FolderSource::ListControls() const {
  if (width_ == 0) return {};
  return {
      {ControlId::kWidth, int64_t{width_}, int64_t{width_}, int64_t{width_}, true},
      {ControlId::kHeight, int64_t{height_}, int64_t{height_}, int64_t{height_}, true},
      {ControlId::kPixelFormat, std::string(PixelFormatName(gray_ ? PixelFormat::kGray8 : PixelFormat::kBGR8)),
       std::string(PixelFormatName(gray_ ? PixelFormat::kGray8 : PixelFormat::kBGR8)),
       std::string(PixelFormatName(gray_ ? PixelFormat::kGray8 : PixelFormat::kBGR8)), true},
  };
}

StatusOr<ControlValue> FolderSource::GetControl(ControlId id) const {
  if (width_ != 0) {
    if (id == ControlId::kWidth) return ControlValue(int64_t{width_});
    if (id == ControlId::kHeight) return ControlValue(int64_t{height_});
    if (id == ControlId::kPixelFormat)
      return ControlValue(std::string(PixelFormatName(gray_ ? PixelFormat::kGray8 : PixelFormat::kBGR8)));
  }
  return FrameSource::GetControl(id);
}

std::vector<std::string> FolderSource::files() const {
  std::vector<std::string> paths;
  for (const Item& item : items_) paths.push_back(item.path);
  return paths;
}

Status FolderSource::LoadManifest(const std::string& manifest_path) {
  std::vector<uint8_t> bytes;
  VS_RETURN_IF_ERROR(ReadFileBytes(manifest_path, &bytes));
  const std::string fix = "; fix it, or delete it to replay " + dir_ + " in name order";
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(bytes.begin(), bytes.end());
  } catch (const nlohmann::json::exception& e) {
    return Status(StatusCode::kCorrupt, manifest_path + " is not valid JSON (" + e.what() + ")" + fix);
  }
  if (!json.is_array())
    return Status(StatusCode::kCorrupt,
                  manifest_path + " must be a JSON array of {\"file\": ..., \"timestamp_s\": ...}" + fix);
  std::optional<double> previous;
  for (size_t i = 0; i < json.size(); ++i) {
    const nlohmann::json& entry = json[i];
    const std::string where = manifest_path + " entry " + std::to_string(i);
    if (!entry.is_object() || !entry.contains("file") || !entry["file"].is_string() ||
        !entry.contains("timestamp_s") || !entry["timestamp_s"].is_number())
      return Status(StatusCode::kCorrupt, where + " needs \"file\" (string) and \"timestamp_s\" (number)" + fix);
    Item item;
    item.name = entry["file"].get<std::string>();
    item.timestamp_s = entry["timestamp_s"].get<double>();
    if (!std::isfinite(*item.timestamp_s))
      return Status(StatusCode::kCorrupt, where + " has a non-finite timestamp" + fix);
    if (previous && *item.timestamp_s < *previous)
      return Status(StatusCode::kCorrupt, where + " (" + item.name + ") goes back in time (" +
                                              std::to_string(*item.timestamp_s) + " s after " +
                                              std::to_string(*previous) + " s); list frames in capture order" + fix);
    previous = item.timestamp_s;
    const fs::path file(item.name);
    item.path = file.is_absolute() ? file.string() : (fs::path(dir_) / file).string();
    std::error_code ec;
    if (!fs::is_regular_file(item.path, ec))
      return Status(StatusCode::kNotFound, manifest_path + " lists " + item.name + ", which is not in " + dir_ +
                                               "; restore the file or remove its entry");
    item.name = file.filename().string();
    items_.push_back(std::move(item));
  }
  if (items_.empty())
    return Status(StatusCode::kNotFound, manifest_path + " lists no frames; add entries or delete it");
  has_manifest_ = true;
  return Status::Ok();
}

Status FolderSource::DoOpen() {
  items_.clear();
  has_manifest_ = false;
  width_ = height_ = 0;
  std::error_code ec;
  if (!fs::exists(dir_, ec))
    return Status(StatusCode::kNotFound,
                  "folder " + dir_ + " does not exist; check the path given to folder:<dir>");
  if (!fs::is_directory(dir_, ec))
    return Status(StatusCode::kNotFound,
                  dir_ + " is not a folder; pass folder:<directory of frames>, or video:<file> for a video");
  if (!options_.manifest.empty()) {
    const std::string manifest_path = (fs::path(dir_) / options_.manifest).string();
    if (fs::exists(manifest_path, ec)) {
      VS_RETURN_IF_ERROR(LoadManifest(manifest_path));
    } else if (options_.manifest != FolderSourceOptions().manifest) {
      return Status(StatusCode::kNotFound, "manifest " + manifest_path +
                                               " (manifest= in the folder: URI) does not exist; check its name");
    }
  }
  if (!has_manifest_) {
    for (fs::directory_iterator it(dir_, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (name.empty() || name[0] == '.') continue;
      std::error_code file_ec;
      if (!it->is_regular_file(file_ec) || !HasImageExtension(it->path().string())) continue;
      items_.push_back({it->path().string(), name, std::nullopt});
    }
    if (ec)
      return Status(StatusCode::kIoError, "cannot list folder " + dir_ + ": " + ec.message() + "; check its permissions");
    std::sort(items_.begin(), items_.end(), [](const Item& a, const Item& b) { return NaturalLess(a.name, b.name); });
  }
  if (items_.empty())
    return Status(StatusCode::kNotFound, "folder " + dir_ +
                                             " has no image files (jpg, jpeg, png, tif, tiff, bmp, ppm, pgm); "
                                             "point folder: at the folder that holds the frames");
  if (options_.real_time && !has_manifest_)
    return Status(StatusCode::kInvalidArgument,
                  "realtime=1 replays by the timestamps of a manifest, and " + dir_ + " has no " +
                      (options_.manifest.empty() ? std::string("manifest") : options_.manifest) +
                      "; add one, or use fps=<rate> instead");
  // The first good image fixes size and colour for the whole replay.
  std::string first_error;
  for (const Item& item : items_) {
    std::vector<uint8_t> bytes;
    Status read = ReadFileBytes(item.path, &bytes, MaxFileBytes(options_.max_pixels));
    StatusOr<ImageHeader> header = read.ok() ? CheckedHeader(bytes, item.path, options_.max_pixels)
                                             : StatusOr<ImageHeader>(read);
    if (header.ok()) {
      std::string error;
      const cv::Mat image = DecodeImageInto(bytes.data(), bytes.size(),
                                            cv::IMREAD_ANYCOLOR | cv::IMREAD_IGNORE_ORIENTATION, cv::Mat(), &error);
      if (!image.empty() && image.cols == header->width && image.rows == header->height) {
        width_ = image.cols;
        height_ = image.rows;
        gray_ = image.channels() == 1;
        natural_gray_ = gray_;
        first_good_name_ = item.name;
        break;
      }
      header = CorruptFile(item.path, "cannot be decoded (damaged image data" + (error.empty() ? "" : ": " + error) + ")");
    }
    if (first_error.empty()) first_error = header.status().message();
  }
  if (width_ == 0)
    return Status(StatusCode::kCorrupt, "none of the " + std::to_string(items_.size()) + " image files in " + dir_ +
                                            " could be decoded (first: " + first_error + ")");
  return Status::Ok();
}

ConfigStatus FolderSource::DoConfigure(StreamConfig* config, std::string* message) {
  std::vector<std::string> changes;
  const std::string size = std::to_string(width_) + "x" + std::to_string(height_);
  if ((config->width != 0 && config->width != width_) || (config->height != 0 && config->height != height_))
    changes.push_back("size " + std::to_string(config->width) + "x" + std::to_string(config->height) + " -> " +
                      size + " (the size of " + first_good_name_ + "; a replay does not resize)");
  config->width = width_;
  config->height = height_;

  const PixelFormat natural = natural_gray_ ? PixelFormat::kGray8 : PixelFormat::kBGR8;
  if (config->pixel_format == PixelFormat::kGray8 || config->pixel_format == PixelFormat::kBGR8) {
    gray_ = config->pixel_format == PixelFormat::kGray8;
  } else {
    if (config->pixel_format != PixelFormat::kAny)
      changes.push_back(std::string("pixel format ") + PixelFormatName(config->pixel_format) + " -> " +
                        PixelFormatName(natural) + " (a folder replay delivers Mono8 or BGR8)");
    gray_ = natural_gray_;
    config->pixel_format = natural;
  }

  ReplayPacing pacing;
  pacing.real_time = options_.real_time;
  if (options_.real_time) {
    const double span = *items_.back().timestamp_s - *items_.front().timestamp_s;
    pacing.timestamp_rate = span > 0 ? (items_.size() - 1) / span : 0.0;
  }
  pacing.timestamps_of = "the manifest's";
  pacing.fps = options_.fps;
  pacing.fps_in = "the folder: URI";
  return ConfigureReplayPacing(config, pacing, "folder:" + dir_, std::move(changes), &pace_fps_, &buffer_count_,
                               message);
}

Status FolderSource::LoadFrame(const Item& item, ReplayChannel* channel, Frame* frame) {
  std::vector<uint8_t> bytes;
  VS_RETURN_IF_ERROR(ReadFileBytes(item.path, &bytes, MaxFileBytes(options_.max_pixels)));
  StatusOr<ImageHeader> header = CheckedHeader(bytes, item.path, options_.max_pixels);
  if (!header.ok()) return header.status();
  if (header->width != width_ || header->height != height_)
    return Status(StatusCode::kInvalidArgument,
                  item.path + " is " + std::to_string(header->width) + "x" + std::to_string(header->height) +
                      " but this replay is " + std::to_string(width_) + "x" + std::to_string(height_) +
                      " (the size of " + first_good_name_ +
                      "); one replay shares one set of intrinsics, so frames are not resized: move it to a "
                      "folder of its own");
  cv::Mat buffer;
  std::shared_ptr<void> lease;
  if (!channel->AcquireBuffer(height_, width_, gray_ ? CV_8UC1 : CV_8UC3, &buffer, &lease))
    return Status(StatusCode::kCancelled, "replay stopped");
  const int flags = (gray_ ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR) | cv::IMREAD_IGNORE_ORIENTATION;
  std::string error;
  const cv::Mat decoded = DecodeImageInto(bytes.data(), bytes.size(), flags, buffer, &error);
  if (decoded.empty())
    return CorruptFile(item.path, "cannot be decoded (damaged image data" + (error.empty() ? "" : ": " + error) + ")");
  if (decoded.cols != width_ || decoded.rows != height_)
    return CorruptFile(item.path, "decodes to a different size than its header declares");
  frame->copies = 0;
  if (decoded.data != buffer.data) {  // the decoder allocated its own: one copy into the pool
    decoded.copyTo(buffer);
    frame->copies = 1;
  }
  frame->image = buffer;
  frame->lease = std::move(lease);
  frame->source_name = item.name;
  frame->source_format = header->format == "jpeg" ? PixelFormat::kMJPEG
                                                  : (gray_ ? PixelFormat::kGray8 : PixelFormat::kBGR8);
  frame->metadata["path"] = item.path;
  if (CarriesExif(header->format)) {
    StatusOr<ExifInfo> exif = ReadExifFromBuffer(bytes, item.path);
    if (exif.ok() && !exif->empty()) frame->exif = *exif;
    if (!exif.ok()) frame->metadata["exif_error"] = exif.status().message();
  }
  return Status::Ok();
}

void FolderSource::Produce(ReplayChannel* channel) {
  const std::chrono::steady_clock::time_point start_time = producer_.start_time();
  const size_t count = items_.size();
  // With a manifest and loop=1, each pass continues the timeline by one mean interval.
  double first_s = 0.0, pass_s = 0.0;
  if (has_manifest_) {
    first_s = *items_.front().timestamp_s;
    const double span = *items_.back().timestamp_s - first_s;
    pass_s = span + (count > 1 ? span / static_cast<double>(count - 1) : 1.0);
  }
  for (uint64_t k = 0; options_.loop || k < count; ++k) {
    const Item& item = items_[k % count];
    const uint64_t pass = k / count;
    Frame frame;
    Status status = LoadFrame(item, channel, &frame);
    if (channel->cancelled()) return;
    if (!status.ok()) {
      ++bad_files_;
      if (!channel->PushError(status)) return;
      continue;
    }
    ++decoded_;
    frame.sequence = k;
    std::optional<std::chrono::steady_clock::time_point> due;
    if (has_manifest_) {
      const double t = *item.timestamp_s + static_cast<double>(pass) * pass_s;
      frame.timestamp_ns = std::llround(t * 1e9);
      if (options_.real_time)
        due = start_time + std::chrono::nanoseconds(std::llround((t - first_s) * 1e9));
    }
    if (pace_fps_ > 0) {
      const int64_t offset_ns = std::llround(static_cast<double>(k) / pace_fps_ * 1e9);
      if (!has_manifest_) frame.timestamp_ns = offset_ns;
      due = start_time + std::chrono::nanoseconds(offset_ns);
    }
    if (!has_manifest_ && pace_fps_ <= 0)
      frame.timestamp_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                               std::chrono::steady_clock::now().time_since_epoch())
                               .count();
    if (due && !channel->WaitUntil(*due)) return;
    if (!channel->Push(std::move(frame))) return;
  }
  channel->Finish(Status(StatusCode::kEndOfStream,
                         "folder:" + dir_ + ": end of the replay (" + std::to_string(count) + " files, " +
                             std::to_string(bad_files_.load()) + " skipped)"));
}

Status FolderSource::DoStart() {
  decoded_ = 0;
  bad_files_ = 0;
  producer_.Start(buffer_count_, [this](ReplayChannel* channel) { Produce(channel); });
  return Status::Ok();
}

Status FolderSource::DoNext(Frame* frame, std::chrono::milliseconds timeout) {
  return producer_.Next(frame, timeout);
}

Status FolderSource::DoStop() {
  producer_.Stop();
  return Status::Ok();
}

void FolderSource::DoClose() {
  items_.clear();
  has_manifest_ = false;
  width_ = height_ = 0;
}

Backend MakeFolderBackend() {
  Backend backend;
  backend.scheme = "folder";
  backend.description =
      "replay of a recorded frame folder (jpg/png/tif/bmp/ppm in name order, or frames.json with timestamps)";
  backend.capabilities = kCapReplay | kCapMetadata;
  backend.built = true;
  backend.create = [](const std::string& location) -> StatusOr<std::unique_ptr<FrameSource>> {
    std::string dir;
    StatusOr<FolderSourceOptions> options = ParseFolderLocation(location, &dir);
    if (!options.ok()) return options.status();
    return std::unique_ptr<FrameSource>(new FolderSource(dir, *options));
  };
  return backend;
}

}  // namespace viewsphere
