#include "capture/session_store.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <limits>
#include <set>
#include <stdexcept>
#include <utility>

#include <opencv2/imgcodecs.hpp>

#include "capture/durable_file.h"
#include "capture/image_header.h"

namespace viewsphere {

namespace {

constexpr const char* kManifestName = "session.json";
constexpr const char* kJournalName = "journal.jsonl";
constexpr const char* kLockName = ".lock";
constexpr const char* kShotsDir = "shots";
constexpr const char* kTempSuffix = ".tmp";
constexpr const char* kFormatName = "viewsphere-session";

// session.json and journal.jsonl are read whole. A shot line is ~600 bytes,
// so this is hundreds of thousands of shots; anything larger is not ours and
// is reported instead of being read into memory.
constexpr uint64_t kMaxMetadataFileBytes = uint64_t{256} << 20;

// Shot ids are 1..kMaxShotId: at most 9 digits in a shot file name, and
// next_shot_id() cannot overflow an int.
constexpr int kMaxShotId = 999999999;

// ReadFile results that are not errnos.
constexpr int kNotRegularFile = -1;  // a folder, FIFO or device where a file belongs
constexpr int kFileTooLarge = -2;    // larger than the limit given to ReadFile

std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty()) return b;
  if (a.back() == '/') return a + b;
  return a + "/" + b;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string UtcNowIso8601() {
  std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

// EXIF DateTimeOriginal is local time without a zone.
std::string ExifNow() {
  std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y:%m:%d %H:%M:%S", &tm);
  return buf;
}

std::string Fnv1a64Hex(const uint8_t* data, size_t size) {
  uint64_t hash = 14695981039346656037ull;
  for (size_t i = 0; i < size; ++i) {
    hash ^= data[i];
    hash *= 1099511628211ull;
  }
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(hash));
  return buf;
}

bool IsSymlink(const std::string& path) {
  struct stat st{};
  return ::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode);
}

std::string SymlinkMessage(const std::string& path) {
  return path + " is a symbolic link, and a session's own files and folders must not be links (one planted in a "
                "session could redirect its writes outside it): remove the link, or replace it with the file it "
                "points to";
}

std::string SizeText(uint64_t bytes) {
  if (bytes >= (uint64_t{1} << 30) && bytes % (uint64_t{1} << 30) == 0) return std::to_string(bytes >> 30) + " GiB";
  return std::to_string(bytes >> 20) + " MiB";
}

// Turns an errno from writing `path` into a Status that says what to do.
Status WriteError(int err, const std::string& path, const std::string& session_dir) {
  if (err == ELOOP && IsSymlink(path)) return Status(StatusCode::kCorrupt, SymlinkMessage(path));
  if (err == kNotRegularFile)
    return Status(StatusCode::kCorrupt, path + " is not a regular file (a folder, FIFO or device is in its place); "
                                               "move it out of the session folder");
  if (err == ENOSPC || err == EDQUOT)
    return Status(StatusCode::kNoSpace, "no space left on the device while writing " + path +
                                            "; free some space or choose another --session directory "
                                            "(everything saved before in " + session_dir + " is safe)");
  if (err == EROFS)
    return Status(StatusCode::kIoError, path + " is on a read-only file system; choose another --session directory");
  if (err == EACCES || err == EPERM)
    return Status(StatusCode::kIoError, "permission denied writing " + path +
                                            "; fix the permissions or choose another --session directory");
  return Status(StatusCode::kIoError, std::string("cannot write ") + path + ": " + std::strerror(err) +
                                          "; check the disk (everything saved before in " + session_dir +
                                          " is safe)");
}

int FsyncDirPath(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return errno;
  int err = ::fsync(fd) == 0 ? 0 : errno;
  ::close(fd);
  return err;
}

// Reads what is left of `fd` into `out`, at most `max_bytes` (more: kFileTooLarge).
int ReadFd(int fd, uint64_t max_bytes, std::string* out) {
  out->clear();
  char buf[1 << 16];
  for (;;) {
    ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    if (n == 0) return 0;
    if (out->size() + static_cast<size_t>(n) > max_bytes) return kFileTooLarge;
    out->append(buf, static_cast<size_t>(n));
  }
}

// Opens a regular file for reading (never blocking on a FIFO); with
// `follow_links` false a symbolic link fails with ELOOP. Returns the fd, or
// -1 with `*err` set (an errno or kNotRegularFile); `*size` is its size.
int OpenForRead(const std::string& path, bool follow_links, uint64_t* size, int* err) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | (follow_links ? 0 : O_NOFOLLOW));
  if (fd < 0) {
    *err = errno;
    return -1;
  }
  struct stat st{};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    *err = S_ISREG(st.st_mode) ? errno : kNotRegularFile;
    ::close(fd);
    return -1;
  }
  *size = static_cast<uint64_t>(st.st_size);
  return fd;
}

// Reads a whole session file (session.json, journal.jsonl) without following
// a symbolic link; returns 0, an errno, kNotRegularFile or kFileTooLarge.
int ReadFile(const std::string& path, std::string* out, uint64_t max_bytes = kMaxMetadataFileBytes) {
  out->clear();
  uint64_t size = 0;
  int err = 0;
  int fd = OpenForRead(path, /*follow_links=*/false, &size, &err);
  if (fd < 0) return err;
  err = size > max_bytes ? kFileTooLarge : ReadFd(fd, max_bytes, out);
  ::close(fd);
  if (err != 0) out->clear();
  return err;
}

// Words for a ReadFile result other than 0.
std::string ReadErrorText(int err, const std::string& path, uint64_t max_bytes = kMaxMetadataFileBytes) {
  if (err == ELOOP && IsSymlink(path)) return SymlinkMessage(path);
  if (err == kNotRegularFile)
    return path + " is not a regular file (a folder, FIFO or device is in its place); restore it from a backup";
  if (err == kFileTooLarge)
    return path + " is larger than " + SizeText(max_bytes) +
           ", more than viewsphere ever writes there: it was replaced or damaged; restore it from a backup";
  return "cannot read " + path + ": " + std::strerror(err) + "; check the disk and permissions";
}

bool IsDirectory(const std::string& path) {
  struct stat st{};
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

bool IsFile(const std::string& path) {
  struct stat st{};
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::vector<std::string> ListDir(const std::string& path) {
  std::vector<std::string> names;
  DIR* d = ::opendir(path.c_str());
  if (!d) return names;
  while (dirent* e = ::readdir(d)) {
    std::string name = e->d_name;
    if (name != "." && name != "..") names.push_back(name);
  }
  ::closedir(d);
  std::sort(names.begin(), names.end());
  return names;
}

// Id of a shot file name exactly as ShotFileName() writes it ("0012.jpg"), or 0.
int ShotIdFromName(const std::string& name) {
  if (!EndsWith(name, ".jpg")) return 0;
  std::string digits = name.substr(0, name.size() - 4);
  if (digits.size() < 4 || digits.size() > 9) return 0;
  for (char c : digits)
    if (c < '0' || c > '9') return 0;
  const int id = std::stoi(digits);
  return id > 0 && ShotFileName(id) == std::string(kShotsDir) + "/" + name ? id : 0;
}

// ---- UTF-8 -----------------------------------------------------------------

// Length of the well-formed UTF-8 sequence at s[i] (RFC 3629: no overlong
// forms, no surrogates, at most U+10FFFF), or 0.
size_t Utf8SequenceLength(std::string_view s, size_t i) {
  const auto byte = [&s](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = byte(i);
  if (c < 0x80) return 1;
  size_t n = 0;
  unsigned char lo = 0x80, hi = 0xBF;  // allowed range of the second byte
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;
    if (c == 0xED) hi = 0x9F;
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  if (byte(i + 1) < lo || byte(i + 1) > hi) return 0;
  for (size_t k = 2; k < n; ++k)
    if (byte(i + k) < 0x80 || byte(i + k) > 0xBF) return 0;
  return n;
}

// The first field of `j` (a path like "camera.model", "options.app.folder",
// object keys included) holding text that is not UTF-8, with that text.
std::optional<std::pair<std::string, std::string>> FirstNonUtf8(const nlohmann::json& j, const std::string& path) {
  if (j.is_string()) {
    const std::string& text = j.get_ref<const std::string&>();
    if (!IsValidUtf8(text)) return std::make_pair(path, text);
  } else if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      const std::string field = path.empty() ? it.key() : path + "." + it.key();
      if (!IsValidUtf8(it.key())) return std::make_pair(field, it.key());
      if (auto found = FirstNonUtf8(it.value(), field)) return found;
    }
  } else if (j.is_array()) {
    for (size_t i = 0; i < j.size(); ++i)
      if (auto found = FirstNonUtf8(j[i], path + "[" + std::to_string(i) + "]")) return found;
  }
  return std::nullopt;
}

Status NotUtf8(const std::string& what, const std::string& text) {
  return Status(StatusCode::kInvalidArgument,
                what + " is not valid UTF-8: '" + EscapeNonUtf8(text) + "' (\\xNN marks the bytes that are not), and "
                "the session's JSON files hold only UTF-8 text; if it comes from a file or folder name, rename that "
                "file or folder to a UTF-8 name (e.g. with convmv) and try again");
}

// nlohmann::json::dump throws (type_error 316) on text that is not UTF-8.
// What the store writes is checked before it gets here; this keeps any
// other slip a Status.
StatusOr<std::string> DumpJson(const nlohmann::json& j, int indent, const std::string& path) {
  try {
    return j.dump(indent);
  } catch (const std::exception& e) {
    return Status(StatusCode::kInvalidArgument, "cannot write " + path + ": " + e.what());
  }
}

// ---- JSON ------------------------------------------------------------------

nlohmann::json ControlValueToJson(const ControlValue& value) {
  return std::visit([](const auto& v) { return nlohmann::json(v); }, value);
}

// A value of session.json or a journal line that is missing, of the wrong
// type or out of range; the message names the field ("shots[2].width").
class FieldError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

std::string FieldPath(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }

// A short form of `value` for messages.
std::string ShortDump(const nlohmann::json& value) {
  std::string text = value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text;
}

[[noreturn]] void BadField(const std::string& field, const std::string& expected, const nlohmann::json& got) {
  throw FieldError("field \"" + field + "\" must be " + expected + ", got " + ShortDump(got));
}

const nlohmann::json* Find(const nlohmann::json& object, const std::string& key) {
  auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

const nlohmann::json& Require(const nlohmann::json& object, const std::string& path, const std::string& key) {
  const nlohmann::json* value = Find(object, key);
  if (!value) throw FieldError("field \"" + FieldPath(path, key) + "\" is missing");
  return *value;
}

void ExpectObject(const nlohmann::json& value, const std::string& field) {
  if (!value.is_object()) BadField(field, "an object", value);
}

std::string StringValue(const nlohmann::json& value, const std::string& field) {
  if (!value.is_string()) BadField(field, "a string", value);
  return value.get<std::string>();
}

std::string GetString(const nlohmann::json& object, const std::string& path, const std::string& key) {
  return StringValue(Require(object, path, key), FieldPath(path, key));
}

std::string GetString(const nlohmann::json& object, const std::string& path, const std::string& key,
                      const std::string& fallback) {
  const nlohmann::json* value = Find(object, key);
  return value ? StringValue(*value, FieldPath(path, key)) : fallback;
}

std::string RangeText(int64_t min, int64_t max) {
  if (min == 1 && max == std::numeric_limits<int>::max()) return "a positive integer";
  if (min == 0 && max == std::numeric_limits<int64_t>::max()) return "an integer >= 0";
  if ((min == std::numeric_limits<int64_t>::min() && max == std::numeric_limits<int64_t>::max()) ||
      (min == std::numeric_limits<int>::min() && max == std::numeric_limits<int>::max()))
    return "an integer";
  return "an integer from " + std::to_string(min) + " to " + std::to_string(max);
}

int64_t IntegerValue(const nlohmann::json& value, const std::string& field, int64_t min, int64_t max) {
  if (!value.is_number_integer()) BadField(field, RangeText(min, max), value);
  if (value.is_number_unsigned()) {
    const uint64_t v = value.get<uint64_t>();
    if (v > static_cast<uint64_t>(max)) BadField(field, RangeText(min, max), value);
    return static_cast<int64_t>(v);
  }
  const int64_t v = value.get<int64_t>();
  if (v < min || v > max) BadField(field, RangeText(min, max), value);
  return v;
}

int64_t GetInteger(const nlohmann::json& object, const std::string& path, const std::string& key, int64_t min,
                   int64_t max) {
  return IntegerValue(Require(object, path, key), FieldPath(path, key), min, max);
}

int64_t GetInteger(const nlohmann::json& object, const std::string& path, const std::string& key, int64_t min,
                   int64_t max, int64_t fallback) {
  const nlohmann::json* value = Find(object, key);
  return value ? IntegerValue(*value, FieldPath(path, key), min, max) : fallback;
}

int GetInt(const nlohmann::json& object, const std::string& path, const std::string& key, int min = 1) {
  return static_cast<int>(GetInteger(object, path, key, min, std::numeric_limits<int>::max()));
}

uint64_t GetUnsigned(const nlohmann::json& object, const std::string& path, const std::string& key) {
  const nlohmann::json& value = Require(object, path, key);
  if (!value.is_number_unsigned()) BadField(FieldPath(path, key), "an integer >= 0", value);
  return value.get<uint64_t>();
}

// A number; null (how the store writes NaN and infinities) gives `null_value`.
double GetNumber(const nlohmann::json& object, const std::string& path, const std::string& key, double fallback,
                 double null_value = std::numeric_limits<double>::quiet_NaN()) {
  const nlohmann::json* value = Find(object, key);
  if (!value) return fallback;
  if (value->is_null()) return null_value;
  if (!value->is_number()) BadField(FieldPath(path, key), "a number", *value);
  return value->get<double>();
}

bool GetBool(const nlohmann::json& object, const std::string& path, const std::string& key, bool fallback) {
  const nlohmann::json* value = Find(object, key);
  if (!value) return fallback;
  if (!value->is_boolean()) BadField(FieldPath(path, key), "true or false", *value);
  return value->get<bool>();
}

ControlValue ControlValueFromJson(const nlohmann::json& j, const std::string& field) {
  if (j.is_boolean()) return j.get<bool>();
  if (j.is_number_integer() && !j.is_number_unsigned()) return j.get<int64_t>();
  if (j.is_number_unsigned() && j.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<int64_t>::max()))
    return static_cast<int64_t>(j.get<uint64_t>());
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) return j.get<std::string>();
  BadField(field, "a bool, number or string", j);
}

// The options a session was recorded with (session.json "options"): any
// object, but the keys the recorder (RecordOptions::ToJson) and the commands
// (the "app" object of replay, capture and demo) write, and that `viewsphere
// resume` reads back, must have their types.
void CheckOptionsJson(const nlohmann::json& options) {
  ExpectObject(options, "options");
  const std::string path = "options";
  for (const char* key : {"camera", "camera_params", "calibration", "pixel_format"})
    (void)GetString(options, path, key, "");
  for (const char* key : {"interval_s", "lens_focal_mm", "fps"}) {
    const nlohmann::json* value = Find(options, key);
    if (value && !value->is_number()) BadField(FieldPath(path, key), "a number", *value);
  }
  for (const char* key : {"count", "width", "height"})
    (void)GetInteger(options, path, key, 0, std::numeric_limits<int>::max(), 0);
  (void)GetInteger(options, path, "jpeg_quality", 1, 100, 95);
  for (const char* key : {"lock_controls", "keys"}) (void)GetBool(options, path, key, false);
  if (const nlohmann::json* motion = Find(options, "check_motion");
      motion && !motion->is_boolean() && *motion != nlohmann::json("auto"))
    BadField("options.check_motion", "true, false or \"auto\"", *motion);
  if (const nlohmann::json* quality = Find(options, "quality")) {
    ExpectObject(*quality, "options.quality");
    for (auto it = quality->begin(); it != quality->end(); ++it)
      if (!it.value().is_number()) BadField("options.quality." + it.key(), "a number", it.value());
  }
  const nlohmann::json* app = Find(options, "app");
  if (!app) return;
  const std::string app_path = "options.app";
  ExpectObject(*app, app_path);
  for (const char* key : {"command", "folder", "object"}) (void)GetString(*app, app_path, key, "");
  for (const char* key : {"strict", "quality_gate", "guided"}) (void)GetBool(*app, app_path, key, false);
  for (const char* key : {"seed", "person_seed"})
    if (const nlohmann::json* value = Find(*app, key); value && !value->is_number_unsigned())
      BadField(FieldPath(app_path, key), "an integer >= 0", *value);
  for (const char* key : {"width", "height"})
    (void)GetInteger(*app, app_path, key, 1, std::numeric_limits<int>::max(), 1);
  (void)GetInteger(*app, app_path, "max_shots", 0, std::numeric_limits<int>::max(), 0);
  if (const nlohmann::json* focal = Find(*app, "focal_px");
      focal && !(focal->is_number() && focal->get<double>() > 0.0))
    BadField("options.app.focal_px", "a number > 0", *focal);
}

CameraIntrinsics IntrinsicsFromJson(const nlohmann::json& j) {
  const std::string path = "intrinsics";
  ExpectObject(j, path);
  CameraIntrinsics k;
  k.model = GetString(j, path, "model");
  k.width = static_cast<int>(
      GetInteger(j, path, "width", std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
  k.height = static_cast<int>(
      GetInteger(j, path, "height", std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
  const nlohmann::json& params = Require(j, path, "params");
  if (!params.is_array()) BadField("intrinsics.params", "an array of numbers", params);
  for (size_t i = 0; i < params.size(); ++i) {
    if (!params[i].is_number())
      BadField("intrinsics.params[" + std::to_string(i) + "]", "a finite number", params[i]);
    k.params.push_back(params[i].get<double>());
  }
  k.source = GetString(j, path, "source", "");
  if (Status check = k.Check(); !check.ok())
    throw FieldError("field \"intrinsics\" is invalid: " + check.message());
  return k;
}

SessionHeader HeaderFromJson(const nlohmann::json& j) {
  SessionHeader h;
  h.created = GetString(j, "", "created");
  const nlohmann::json& cam = Require(j, "", "camera");
  ExpectObject(cam, "camera");
  h.camera.uri = GetString(cam, "camera", "uri");
  h.camera.backend = GetString(cam, "camera", "backend", "");
  h.camera.model = GetString(cam, "camera", "model", "");
  h.camera.serial = GetString(cam, "camera", "serial", "");
  h.camera.pixel_pitch_um = GetNumber(cam, "camera", "pixel_pitch_um", 0.0, 0.0);
  if (!(h.camera.pixel_pitch_um >= 0.0))
    BadField("camera.pixel_pitch_um", "a number >= 0 (0: unknown)", cam.at("pixel_pitch_um"));
  if (const nlohmann::json* k = Find(j, "intrinsics"); k && !k->is_null()) h.intrinsics = IntrinsicsFromJson(*k);
  if (const nlohmann::json* controls = Find(j, "locked_controls")) {
    ExpectObject(*controls, "locked_controls");
    for (auto it = controls->begin(); it != controls->end(); ++it)
      h.locked_controls[it.key()] = ControlValueFromJson(it.value(), "locked_controls." + it.key());
  }
  if (const nlohmann::json* options = Find(j, "options"); options && !options->is_null()) {
    CheckOptionsJson(*options);
    h.options = *options;
  }
  return h;
}

// `path`: where the shot is ("shots[2]" in session.json, "shot" in a journal line).
ShotRecord ShotFromJson(const nlohmann::json& j, const std::string& path) {
  ExpectObject(j, path);
  ShotRecord s;
  s.id = static_cast<int>(GetInteger(j, path, "id", 1, kMaxShotId));
  s.file = GetString(j, path, "file");
  s.timestamp_ns = GetInteger(j, path, "timestamp_ns", std::numeric_limits<int64_t>::min(),
                              std::numeric_limits<int64_t>::max(), 0);
  s.saved_at = GetString(j, path, "saved_at", "");
  s.width = GetInt(j, path, "width");
  s.height = GetInt(j, path, "height");
  if (const nlohmann::json* q = Find(j, "quality")) {
    const std::string qpath = FieldPath(path, "quality");
    ExpectObject(*q, qpath);
    s.quality.verdict = GetString(*q, qpath, "verdict", "accept");
    s.quality.sharpness = GetNumber(*q, qpath, "sharpness", 0.0);
    s.quality.relative_sharpness = GetNumber(*q, qpath, "relative_sharpness", 1.0);
    s.quality.clipped_high = GetNumber(*q, qpath, "clipped_high", 0.0);
    s.quality.clipped_low = GetNumber(*q, qpath, "clipped_low", 0.0);
    s.quality.motion_px = GetNumber(*q, qpath, "motion_px", 0.0);
  }
  const std::string status = GetString(j, path, "status");
  std::optional<ShotStatus> parsed = ParseShotStatus(status);
  if (!parsed)
    BadField(FieldPath(path, "status"), "one of \"captured\", \"rejected\", \"registered\", \"failed\", \"removed\"", status);
  s.status = *parsed;
  s.reason = GetString(j, path, "reason", "");
  s.source_name = GetString(j, path, "source_name", "");
  const double distance = GetNumber(j, path, "subject_distance_m", std::numeric_limits<double>::quiet_NaN());
  if (std::isfinite(distance)) s.subject_distance_m = distance;
  s.bytes = GetUnsigned(j, path, "bytes");
  s.checksum = GetString(j, path, "checksum");
  if (s.file != ShotFileName(s.id))
    throw FieldError("field \"" + FieldPath(path, "file") + "\" of shot " + std::to_string(s.id) + " is '" +
                     EscapeNonUtf8(s.file) + "', expected " + ShotFileName(s.id));
  return s;
}

// Checks a header before it is written: everything the readers above would
// refuse, so what is written can always be read back.
Status CheckHeaderForWrite(const SessionHeader& header) {
  if (auto bad = FirstNonUtf8(SessionHeaderToJson(header), ""))
    return NotUtf8("session.json field \"" + EscapeNonUtf8(bad->first) + "\"", bad->second);
  const auto invalid = [](const std::string& message) { return Status(StatusCode::kInvalidArgument, message); };
  if (header.intrinsics)
    if (Status check = header.intrinsics->Check(); !check.ok())
      return invalid("the session's intrinsics (session.json field \"intrinsics\") are invalid: " + check.message());
  if (!(std::isfinite(header.camera.pixel_pitch_um) && header.camera.pixel_pitch_um >= 0.0))
    return invalid("the camera's pixel pitch (session.json field \"camera.pixel_pitch_um\") must be a number >= 0 "
                   "(0: unknown), got " + std::to_string(header.camera.pixel_pitch_um));
  for (const auto& [name, value] : header.locked_controls)
    if (const double* v = std::get_if<double>(&value); v && !std::isfinite(*v))
      return invalid("locked control " + name + " (session.json field \"locked_controls." + name +
                     "\") must be a finite number, got " + std::to_string(*v));
  if (!header.options.is_null()) {
    try {
      CheckOptionsJson(header.options);
    } catch (const FieldError& e) {
      return invalid(std::string("the session options cannot be written to session.json: ") + e.what());
    }
  }
  return Status::Ok();
}

// ---- Loading ---------------------------------------------------------------

// A session as loaded, with what Open() needs to repair it.
struct LoadedSession {
  SessionSnapshot snapshot;
  bool journal_exists = false;
  uint64_t journal_valid_size = 0;  // bytes up to the end of the last acknowledged line
  uint64_t journal_file_size = 0;
  std::vector<std::string> temp_files;    // relative to the session folder
  std::vector<std::string> orphan_files;  // relative to the session folder
};

// Messages and file names are escaped where a name is not UTF-8, so that
// tools may put them into JSON.
void AddProblem(SessionSnapshot* s, SessionProblemKind kind, const std::string& file, const std::string& message,
                bool fatal = true) {
  s->problems.push_back(SessionProblem{kind, EscapeNonUtf8(file), EscapeNonUtf8(message), fatal});
}

// Applies one journal entry to `shots` (keyed by id). Throws with a message on a bad entry.
void ApplyEntry(const nlohmann::json& entry, std::map<int, ShotRecord>* shots) {
  const std::string op = GetString(entry, "", "op");
  if (op == "shot") {
    ShotRecord shot = ShotFromJson(Require(entry, "", "shot"), "shot");
    if (shots->count(shot.id)) throw std::runtime_error("adds shot " + std::to_string(shot.id) + " a second time");
    (*shots)[shot.id] = shot;
  } else if (op == "status") {
    const int id = static_cast<int>(GetInteger(entry, "", "id", 1, kMaxShotId));
    auto it = shots->find(id);
    if (it == shots->end()) throw std::runtime_error("sets the status of unknown shot " + std::to_string(id));
    const std::string name = GetString(entry, "", "status");
    std::optional<ShotStatus> status = ParseShotStatus(name);
    if (!status) BadField("status", "one of \"captured\", \"rejected\", \"registered\", \"failed\", \"removed\"", name);
    it->second.status = *status;
    it->second.reason = GetString(entry, "", "reason", "");
  } else {
    throw std::runtime_error("has the unknown operation '" + op + "'");
  }
}

bool SameShot(const ShotRecord& a, const ShotRecord& b) {
  return a.id == b.id && a.file == b.file && a.bytes == b.bytes && a.checksum == b.checksum &&
         a.width == b.width && a.height == b.height && a.status == b.status && a.reason == b.reason;
}

void CheckShotFile(const std::string& dir, const ShotRecord& shot, const SessionVerifyOptions& options,
                   SessionSnapshot* snap) {
  const std::string path = JoinPath(dir, shot.file);
  // The size is checked before anything is read: an empty file cannot be
  // decoded, and a huge one must not be read into memory.
  uint64_t size = 0;
  int err = 0;
  const int fd = OpenForRead(path, /*follow_links=*/true, &size, &err);
  if (fd < 0 && err == ENOENT) {
    AddProblem(snap, SessionProblemKind::kMissingShot, shot.file,
               "shot " + std::to_string(shot.id) + " is missing: " + path +
                   " does not exist; restore it from a backup or record the session again");
    return;
  }
  if (fd < 0) {
    AddProblem(snap, SessionProblemKind::kMissingShot, shot.file,
               err == kNotRegularFile ? path + " is not a regular file (a folder, FIFO or device is in its place); "
                                               "restore shot " + std::to_string(shot.id) + " from a backup"
                                      : "cannot read " + path + ": " + std::strerror(err) +
                                            "; check the disk and permissions");
    return;
  }
  std::string data;
  if (size == 0) {
    err = 0;
  } else if (size > kMaxShotFileBytes) {
    err = kFileTooLarge;
  } else {
    err = ReadFd(fd, kMaxShotFileBytes, &data);
    if (err == kFileTooLarge) size = kMaxShotFileBytes + 1;  // grew while being read
  }
  ::close(fd);
  if (err == kFileTooLarge) {
    AddProblem(snap, SessionProblemKind::kShotMismatch, shot.file,
               path + " is " + std::to_string(size) + " bytes, larger than the " + SizeText(kMaxShotFileBytes) +
                   " a shot file can be (it was saved with " + std::to_string(shot.bytes) +
                   "): it was replaced or damaged; restore it from a backup");
    return;
  }
  if (err != 0) {
    AddProblem(snap, SessionProblemKind::kMissingShot, shot.file,
               "cannot read " + path + ": " + std::strerror(err) + "; check the disk and permissions");
    return;
  }
  if (data.empty()) {
    AddProblem(snap, SessionProblemKind::kUndecodableShot, shot.file,
               path + " is empty (0 bytes; " + std::to_string(shot.bytes) +
                   " were saved): its data was lost, e.g. by a failing disk or an interrupted copy; restore it "
                   "from a backup");
    return;
  }
  // The marker walk first tells garbage apart from a file that was merely
  // cut (a cut one is a size mismatch below). With the size and checksum it
  // proves the file is the one saved, which decoded when it was saved.
  const auto* bytes = reinterpret_cast<const uint8_t*>(data.data());
  const JpegWalk walk = WalkJpeg(bytes, data.size(), JpegWalkEnd::kEndOfImage);
  bool decodes = walk.ok() ? walk.header.has_sos : walk.defect == JpegDefect::kTruncated;
  if (decodes && options.decode_shots) {
    // Reduced decoding reads every entropy-coded block at a fraction of the cost.
    cv::Mat decoded;
    try {
      decoded = cv::imdecode(cv::Mat(1, static_cast<int>(data.size()), CV_8UC1, data.data()),
                             cv::IMREAD_REDUCED_GRAYSCALE_8);
    } catch (const std::exception&) {
      decoded.release();
    }
    decodes = !decoded.empty();
  }
  if (!decodes) {
    AddProblem(snap, SessionProblemKind::kUndecodableShot, shot.file,
               path + " does not decode as a JPEG image" + (walk.ok() ? "" : " (" + walk.message + ")") +
                   "; restore it from a backup");
    return;
  }
  if (data.size() != shot.bytes) {
    AddProblem(snap, SessionProblemKind::kShotMismatch, shot.file,
               path + " has " + std::to_string(data.size()) + " bytes but " + std::to_string(shot.bytes) +
                   " were saved: it was truncated or replaced; restore it from a backup");
    return;
  }
  if (Fnv1a64Hex(bytes, data.size()) != shot.checksum)
    AddProblem(snap, SessionProblemKind::kShotMismatch, shot.file,
               path + " differs from what was saved (checksum mismatch): it was modified or damaged; "
                      "restore it from a backup");
}

LoadedSession LoadSessionUnguarded(const std::string& dir, const SessionVerifyOptions& options) {
  LoadedSession loaded;
  SessionSnapshot& snap = loaded.snapshot;
  snap.dir = dir;
  if (!IsDirectory(dir)) {
    AddProblem(&snap, SessionProblemKind::kNotASession, "",
               dir + " does not exist or is not a folder; give the folder of a recorded session");
    return loaded;
  }
  const std::string manifest_path = JoinPath(dir, kManifestName);
  const std::string journal_path = JoinPath(dir, kJournalName);
  std::string manifest_text;
  int err = ReadFile(manifest_path, &manifest_text);
  if (err != 0) {
    if (err == ENOENT && !IsFile(journal_path))
      AddProblem(&snap, SessionProblemKind::kNotASession, kManifestName,
                 dir + " is not a viewsphere session (no session.json); record one with 'viewsphere record'");
    else if (err == ENOENT)
      AddProblem(&snap, SessionProblemKind::kBadManifest, kManifestName,
                 manifest_path + " is missing but the folder has a journal: the session is damaged; "
                                 "restore session.json from a backup");
    else
      AddProblem(&snap, SessionProblemKind::kBadManifest, kManifestName, ReadErrorText(err, manifest_path));
    return loaded;
  }

  // The manifest is read before the journal: the journal only grows, so it
  // then covers at least what the manifest was written from.
  std::map<int, ShotRecord> manifest_shots;
  try {
    nlohmann::json manifest = nlohmann::json::parse(manifest_text);
    const nlohmann::json* format = manifest.is_object() ? Find(manifest, "format") : nullptr;
    if (!format || *format != nlohmann::json(kFormatName)) {
      AddProblem(&snap, SessionProblemKind::kUnknownSchema, kManifestName,
                 manifest_path + " is not a viewsphere session manifest (no \"format\": \"" + kFormatName + "\")");
      return loaded;
    }
    snap.schema_version = GetInt(manifest, "", "schema_version", std::numeric_limits<int>::min());
    if (snap.schema_version != kSessionSchemaVersion) {
      AddProblem(&snap, SessionProblemKind::kUnknownSchema, kManifestName,
                 manifest_path + " has schema version " + std::to_string(snap.schema_version) +
                     "; this viewsphere reads version " + std::to_string(kSessionSchemaVersion) +
                     (snap.schema_version > kSessionSchemaVersion ? ": update viewsphere" : ""));
      return loaded;
    }
    snap.manifest_seq = GetUnsigned(manifest, "", "journal_seq");
    snap.header = HeaderFromJson(manifest);
    const nlohmann::json& shots = Require(manifest, "", "shots");
    if (!shots.is_array()) BadField("shots", "an array", shots);
    for (size_t i = 0; i < shots.size(); ++i) {
      ShotRecord shot = ShotFromJson(shots[i], "shots[" + std::to_string(i) + "]");
      if (manifest_shots.count(shot.id))
        throw std::runtime_error("shot " + std::to_string(shot.id) + " is listed twice");
      manifest_shots[shot.id] = shot;
    }
  } catch (const nlohmann::json::parse_error& e) {
    AddProblem(&snap, SessionProblemKind::kBadManifest, kManifestName,
               manifest_path + " is not valid JSON (" + e.what() + "); restore it from a backup");
    return loaded;
  } catch (const std::exception& e) {
    snap.header = SessionHeader();
    AddProblem(&snap, SessionProblemKind::kBadManifest, kManifestName,
               manifest_path + " is damaged: " + e.what() + "; correct it or restore session.json from a backup");
    return loaded;
  }

  // Journal: newline-terminated lines are acknowledged entries (a line is
  // acknowledged only after all of it, newline included, is on disk). An
  // unterminated last line is an append that never completed, or the zeroed
  // tail a crash can leave: never acknowledged. A terminated line that is
  // damaged was acknowledged and changed since: that is fatal, so that no
  // shot it recorded is ever mistaken for an interrupted save and removed.
  std::string journal;
  err = ReadFile(journal_path, &journal);
  loaded.journal_exists = err == 0;
  if (err != 0 && err != ENOENT) {
    AddProblem(&snap, SessionProblemKind::kBadJournal, kJournalName, ReadErrorText(err, journal_path));
    return loaded;
  }
  loaded.journal_file_size = journal.size();
  std::vector<std::pair<size_t, nlohmann::json>> entries;  // (end offset, entry)
  size_t pos = 0;
  int line_number = 0;
  while (pos < journal.size()) {
    ++line_number;
    const size_t nl = journal.find('\n', pos);
    if (nl == std::string::npos) {
      AddProblem(&snap, SessionProblemKind::kTornJournalTail, kJournalName,
                 journal_path + " ends in an incomplete line (an interrupted save, never acknowledged); "
                                "it is ignored and removed on the next recording",
                 false);
      break;
    }
    nlohmann::json entry = nlohmann::json::parse(journal.begin() + static_cast<std::ptrdiff_t>(pos),
                                                 journal.begin() + static_cast<std::ptrdiff_t>(nl), nullptr, false);
    const bool valid = !entry.is_discarded() && entry.is_object() && entry.contains("seq") &&
                       entry["seq"].is_number_unsigned();
    if (!valid) {
      AddProblem(&snap, SessionProblemKind::kBadJournal, kJournalName,
                 journal_path + " line " + std::to_string(line_number) +
                     " is damaged: it is a complete line (so it was acknowledged) but not a journal entry; the "
                     "shots it recorded are kept on disk: restore journal.jsonl from a backup");
      return loaded;
    }
    uint64_t seq = entry["seq"].get<uint64_t>();
    if (seq != entries.size() + 1) {
      AddProblem(&snap, SessionProblemKind::kBadJournal, kJournalName,
                 journal_path + " line " + std::to_string(line_number) + " has entry number " + std::to_string(seq) +
                     ", expected " + std::to_string(entries.size() + 1) + "; restore the journal from a backup");
      return loaded;
    }
    entries.emplace_back(nl + 1, std::move(entry));
    pos = nl + 1;
  }
  loaded.journal_valid_size = entries.empty() ? 0 : entries.back().first;

  if (entries.size() < snap.manifest_seq) {
    AddProblem(&snap, SessionProblemKind::kJournalMismatch, kJournalName,
               journal_path + " has " + std::to_string(entries.size()) + " entries but session.json was written after " +
                   std::to_string(snap.manifest_seq) + ": the journal was truncated or replaced; restore it from a backup");
    return loaded;
  }

  // Replaying the journal up to the manifest must give the manifest's shots.
  std::map<int, ShotRecord> shots;
  const auto matches_manifest = [&manifest_shots](const std::map<int, ShotRecord>& replayed) {
    if (replayed.size() != manifest_shots.size()) return false;
    auto jt = manifest_shots.cbegin();
    for (auto it = replayed.cbegin(); it != replayed.cend(); ++it, ++jt)
      if (!SameShot(it->second, jt->second)) return false;
    return true;
  };
  const auto mismatch = [&] {
    AddProblem(&snap, SessionProblemKind::kJournalMismatch, kManifestName,
               "session.json and journal.jsonl in " + dir +
                   " disagree about the shots; one of them was edited or replaced: restore both from a backup");
  };
  if (snap.manifest_seq == 0 && !matches_manifest(shots)) {
    mismatch();
    return loaded;
  }
  for (size_t i = 0; i < entries.size(); ++i) {
    try {
      ApplyEntry(entries[i].second, &shots);
    } catch (const std::exception& e) {
      AddProblem(&snap, SessionProblemKind::kBadJournal, kJournalName,
                 journal_path + " line " + std::to_string(i + 1) + ": " + e.what() +
                     "; restore the journal from a backup");
      return loaded;
    }
    if (i + 1 == snap.manifest_seq && !matches_manifest(shots)) {
      mismatch();
      return loaded;
    }
  }
  snap.journal_seq = entries.size();
  for (auto& [id, shot] : shots) snap.shots.push_back(shot);

  std::set<int> acknowledged;
  for (const ShotRecord& shot : snap.shots) {
    acknowledged.insert(shot.id);
    CheckShotFile(dir, shot, options, &snap);
  }

  // Leftovers of interrupted writes: only names the store itself writes.
  // The one shot file that can be on disk without a journal entry is the next
  // one (its save was interrupted between the rename and the journal line);
  // any other unknown shot file means the journal lost entries, so it is kept
  // and the session refused.
  const int next_id = snap.shots.empty() ? 1 : snap.shots.back().id + 1;
  std::vector<std::string> unexpected;
  for (const std::string& name : ListDir(dir))
    if (name == std::string(kManifestName) + kTempSuffix) loaded.temp_files.push_back(name);
  const std::string shots_dir = JoinPath(dir, kShotsDir);
  for (const std::string& name : ListDir(shots_dir)) {
    std::string rel = std::string(kShotsDir) + "/" + name;
    if (EndsWith(name, kTempSuffix)) {
      if (ShotIdFromName(name.substr(0, name.size() - std::strlen(kTempSuffix))) > 0) loaded.temp_files.push_back(rel);
    } else if (int id = ShotIdFromName(name); id > 0 && !acknowledged.count(id)) {
      (id == next_id ? loaded.orphan_files : unexpected).push_back(rel);
    }
  }
  for (const std::string& rel : unexpected)
    AddProblem(&snap, SessionProblemKind::kUnacknowledgedShot, rel,
               JoinPath(dir, rel) + " is a shot file that " + kJournalName + " does not list, and not the " +
                   ShotFileName(next_id) + " of an interrupted save: the journal may have lost entries. The file "
                   "is kept; restore " + kJournalName + " from a backup, or move the file out of the session "
                   "folder to continue it");
  for (const std::string& rel : loaded.temp_files)
    AddProblem(&snap, SessionProblemKind::kLeftoverTemp, rel,
               JoinPath(dir, rel) + " is left over from an interrupted write; it is removed on the next recording",
               false);
  for (const std::string& rel : loaded.orphan_files)
    AddProblem(&snap, SessionProblemKind::kUnacknowledgedShot, rel,
               JoinPath(dir, rel) + " was never acknowledged (its save was interrupted); it is removed on the "
                                    "next recording",
               false);
  return loaded;
}

// Reading a session never throws: whatever escapes the checks above (out of
// memory, a library error) becomes a problem too.
LoadedSession LoadSession(const std::string& dir, const SessionVerifyOptions& options) {
  try {
    return LoadSessionUnguarded(dir, options);
  } catch (const std::exception& e) {
    LoadedSession failed;
    failed.snapshot.dir = dir;
    AddProblem(&failed.snapshot, SessionProblemKind::kBadManifest, kManifestName,
               "cannot read the session in " + dir + ": " + e.what());
    return failed;
  } catch (...) {
    LoadedSession failed;
    failed.snapshot.dir = dir;
    AddProblem(&failed.snapshot, SessionProblemKind::kBadManifest, kManifestName,
               "cannot read the session in " + dir + ": unknown error");
    return failed;
  }
}

Status ProblemStatus(const SessionProblem& p) {
  switch (p.kind) {
    case SessionProblemKind::kNotASession: return Status(StatusCode::kNotFound, p.message);
    case SessionProblemKind::kUnknownSchema: return Status(StatusCode::kUnsupported, p.message);
    default: return Status(StatusCode::kCorrupt, p.message);
  }
}

}  // namespace

// ---- Names -----------------------------------------------------------------

const char* ShotStatusName(ShotStatus status) {
  switch (status) {
    case ShotStatus::kCaptured: return "captured";
    case ShotStatus::kRejected: return "rejected";
    case ShotStatus::kRegistered: return "registered";
    case ShotStatus::kFailed: return "failed";
    case ShotStatus::kRemoved: return "removed";
  }
  return "unknown";
}

std::optional<ShotStatus> ParseShotStatus(const std::string& name) {
  for (ShotStatus s : {ShotStatus::kCaptured, ShotStatus::kRejected, ShotStatus::kRegistered, ShotStatus::kFailed,
                       ShotStatus::kRemoved})
    if (name == ShotStatusName(s)) return s;
  return std::nullopt;
}

const char* SessionWriteStepName(SessionWriteStep step) {
  switch (step) {
    case SessionWriteStep::kShotWrite: return "shot write";
    case SessionWriteStep::kShotFsync: return "shot fsync";
    case SessionWriteStep::kShotRename: return "shot rename";
    case SessionWriteStep::kShotDirFsync: return "shot directory fsync";
    case SessionWriteStep::kJournalWrite: return "journal append";
    case SessionWriteStep::kJournalFsync: return "journal fsync";
    case SessionWriteStep::kManifestWrite: return "manifest write";
    case SessionWriteStep::kManifestFsync: return "manifest fsync";
    case SessionWriteStep::kManifestRename: return "manifest rename";
    case SessionWriteStep::kManifestDirFsync: return "manifest directory fsync";
  }
  return "unknown";
}

const char* SessionProblemKindName(SessionProblemKind kind) {
  switch (kind) {
    case SessionProblemKind::kNotASession: return "not a session";
    case SessionProblemKind::kBadManifest: return "bad manifest";
    case SessionProblemKind::kUnknownSchema: return "unknown schema";
    case SessionProblemKind::kBadJournal: return "bad journal";
    case SessionProblemKind::kJournalMismatch: return "journal mismatch";
    case SessionProblemKind::kMissingShot: return "missing shot";
    case SessionProblemKind::kShotMismatch: return "shot mismatch";
    case SessionProblemKind::kUndecodableShot: return "undecodable shot";
    case SessionProblemKind::kTornJournalTail: return "torn journal tail";
    case SessionProblemKind::kLeftoverTemp: return "leftover temp file";
    case SessionProblemKind::kUnacknowledgedShot: return "unacknowledged shot file";
  }
  return "unknown";
}

std::string ShotFileName(int id) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%s/%04d.jpg", kShotsDir, id);
  return buf;
}

bool IsValidUtf8(std::string_view text) {
  for (size_t i = 0; i < text.size();) {
    const size_t n = Utf8SequenceLength(text, i);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

std::string EscapeNonUtf8(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size();) {
    if (const size_t n = Utf8SequenceLength(text, i)) {
      out.append(text.substr(i, n));
      i += n;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\x%02x", static_cast<unsigned char>(text[i]));
      out += buf;
      ++i;
    }
  }
  return out;
}

Status SessionStoreOptions::Check() const {
  if (jpeg_quality < 1 || jpeg_quality > 100)
    return Status(StatusCode::kInvalidArgument, "JPEG quality must be in 1..100, got " + std::to_string(jpeg_quality));
  if (checkpoint_every < 1)
    return Status(StatusCode::kInvalidArgument,
                  "checkpoint interval must be at least 1 shot, got " + std::to_string(checkpoint_every));
  return Status::Ok();
}

Status SessionSnapshot::status() const {
  for (const SessionProblem& p : problems)
    if (p.fatal) return ProblemStatus(p);
  return Status::Ok();
}

SessionSnapshot VerifySession(const std::string& dir, const SessionVerifyOptions& options) {
  return LoadSession(dir, options).snapshot;
}

// ---- JSON ------------------------------------------------------------------

nlohmann::json CameraIntrinsicsToJson(const CameraIntrinsics& k) {
  return {{"model", k.model}, {"width", k.width}, {"height", k.height}, {"params", k.params}, {"source", k.source}};
}

nlohmann::json SessionHeaderToJson(const SessionHeader& h) {
  nlohmann::json j;
  j["created"] = h.created;
  j["camera"] = {{"uri", h.camera.uri},
                 {"backend", h.camera.backend},
                 {"model", h.camera.model},
                 {"serial", h.camera.serial},
                 {"pixel_pitch_um", h.camera.pixel_pitch_um}};
  j["intrinsics"] = h.intrinsics ? CameraIntrinsicsToJson(*h.intrinsics) : nlohmann::json(nullptr);
  nlohmann::json controls = nlohmann::json::object();
  for (const auto& [name, value] : h.locked_controls) controls[name] = ControlValueToJson(value);
  j["locked_controls"] = controls;
  j["options"] = h.options;
  return j;
}

nlohmann::json ShotRecordToJson(const ShotRecord& s) {
  nlohmann::json j;
  j["id"] = s.id;
  j["file"] = s.file;
  j["timestamp_ns"] = s.timestamp_ns;
  j["saved_at"] = s.saved_at;
  j["width"] = s.width;
  j["height"] = s.height;
  j["quality"] = {{"verdict", s.quality.verdict},
                  {"sharpness", s.quality.sharpness},
                  {"relative_sharpness", s.quality.relative_sharpness},
                  {"clipped_high", s.quality.clipped_high},
                  {"clipped_low", s.quality.clipped_low},
                  {"motion_px", s.quality.motion_px}};
  j["status"] = ShotStatusName(s.status);
  j["reason"] = s.reason;
  j["source_name"] = s.source_name;
  j["subject_distance_m"] = s.subject_distance_m ? nlohmann::json(*s.subject_distance_m) : nlohmann::json(nullptr);
  j["bytes"] = s.bytes;
  j["checksum"] = s.checksum;
  return j;
}

// ---- SessionStore ----------------------------------------------------------

bool SessionStore::Exists(const std::string& dir) { return IsFile(JoinPath(dir, kManifestName)); }

SessionStore::~SessionStore() { (void)Close(); }

int SessionStore::Inject(SessionWriteStep step, const std::string& path) const {
  return options_.fault_hook ? options_.fault_hook(step, path) : 0;
}

Status SessionStore::Lock() {
  // The lock every writer of a session takes (capture/durable_file.h), so a
  // post-SfM command and a recorder never write one session at once.
  StatusOr<std::unique_ptr<SessionLock>> lock = SessionLock::Acquire(dir_);
  if (!lock.ok()) return lock.status();
  lock_fd_ = (*lock)->Release();
  return Status::Ok();
}

Status SessionStore::WriteFileAtomically(const std::string& dir_path, int dir_fd, const std::string& name,
                                         const std::vector<uint8_t>& data, SessionWriteStep first_step) {
  const auto step = [first_step](int i) { return static_cast<SessionWriteStep>(static_cast<int>(first_step) + i); };
  const std::string final_path = JoinPath(dir_path, name);
  const std::string temp_name = name + kTempSuffix;
  const std::string temp_path = final_path + kTempSuffix;
  // Relative to the folder's descriptor and without following links: a link
  // planted as the temp name (or a folder swapped for one) cannot redirect the write.
  int fd = ::openat(dir_fd, temp_name.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK,
                    0644);
  if (fd < 0) return WriteError(errno, temp_path, dir_);
  struct stat st{};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    const int err = S_ISREG(st.st_mode) ? errno : kNotRegularFile;
    ::close(fd);
    return WriteError(err, temp_path, dir_);
  }
  const auto fail = [&](int err, const std::string& path) {
    if (fd >= 0) ::close(fd);
    ::unlinkat(dir_fd, temp_name.c_str(), 0);
    return WriteError(err, path, dir_);
  };

  size_t to_write = data.size();
  int injected = Inject(step(0), temp_path);
  if (injected) to_write /= 2;
  size_t done = 0;
  while (done < to_write) {
    ssize_t n = ::write(fd, data.data() + done, to_write - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(errno, temp_path);
    }
    done += static_cast<size_t>(n);
  }
  if (injected) return fail(injected, temp_path);

  if (int err = Inject(step(1), temp_path)) return fail(err, temp_path);
  if (::fsync(fd) != 0) return fail(errno, temp_path);
  if (::close(fd) != 0) {
    fd = -1;
    return fail(errno, temp_path);
  }
  fd = -1;

  if (int err = Inject(step(2), final_path)) return fail(err, final_path);
  if (::renameat(dir_fd, temp_name.c_str(), dir_fd, name.c_str()) != 0) return fail(errno, final_path);

  // After the rename the new file is in place; a failing directory fsync
  // leaves it there but unacknowledged (the caller does not journal it).
  if (int err = Inject(step(3), dir_path)) return WriteError(err, dir_path, dir_);
  if (::fsync(dir_fd) != 0) return WriteError(errno, dir_path, dir_);
  return Status::Ok();
}

Status SessionStore::OpenFolders() {
  dir_fd_ = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd_ < 0) return WriteError(errno, dir_, dir_);
  // shots/ is never followed as a link: the shots must stay in the session.
  shots_dir_fd_ = ::openat(dir_fd_, kShotsDir, O_RDONLY | O_DIRECTORY | O_CLOEXEC | O_NOFOLLOW);
  if (shots_dir_fd_ < 0) {
    const int err = errno;
    const std::string shots_dir = JoinPath(dir_, kShotsDir);
    if (IsSymlink(shots_dir)) return Status(StatusCode::kCorrupt, SymlinkMessage(shots_dir));
    return WriteError(err, shots_dir, dir_);
  }
  return Status::Ok();
}

Status SessionStore::OpenJournal(uint64_t valid_size) {
  const std::string path = JoinPath(dir_, kJournalName);
  journal_fd_ = ::openat(dir_fd_, kJournalName, O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK, 0644);
  if (journal_fd_ < 0) return WriteError(errno, path, dir_);
  struct stat st{};
  if (::fstat(journal_fd_, &st) != 0) return WriteError(errno, path, dir_);
  if (!S_ISREG(st.st_mode)) return WriteError(kNotRegularFile, path, dir_);
  journal_file_size_ = static_cast<uint64_t>(st.st_size);
  journal_valid_size_ = valid_size;
  return Status::Ok();
}

Status SessionStore::AppendJournal(const nlohmann::json& entry) {
  const std::string path = JoinPath(dir_, kJournalName);
  // A torn line from an earlier failed append is never acknowledged: cut it
  // off so the new line starts at a line boundary.
  if (journal_file_size_ != journal_valid_size_) {
    if (::ftruncate(journal_fd_, static_cast<off_t>(journal_valid_size_)) != 0) return WriteError(errno, path, dir_);
    journal_file_size_ = journal_valid_size_;
  }
  StatusOr<std::string> dumped = DumpJson(entry, -1, path);
  if (!dumped.ok()) return dumped.status();
  const std::string line = *dumped + "\n";
  const auto roll_back = [&](int err) {
    if (::ftruncate(journal_fd_, static_cast<off_t>(journal_valid_size_)) == 0) journal_file_size_ = journal_valid_size_;
    return WriteError(err, path, dir_);
  };
  size_t to_write = line.size();
  int injected = Inject(SessionWriteStep::kJournalWrite, path);
  if (injected) to_write /= 2;
  size_t done = 0;
  while (done < to_write) {
    ssize_t n = ::pwrite(journal_fd_, line.data() + done, to_write - done,
                         static_cast<off_t>(journal_valid_size_ + done));
    if (n < 0) {
      if (errno == EINTR) continue;
      return roll_back(errno);
    }
    done += static_cast<size_t>(n);
    journal_file_size_ = std::max(journal_file_size_, journal_valid_size_ + done);
  }
  if (injected) return roll_back(injected);
  if (int err = Inject(SessionWriteStep::kJournalFsync, path)) return roll_back(err);
  if (::fdatasync(journal_fd_) != 0) return roll_back(errno);
  journal_valid_size_ += line.size();
  journal_file_size_ = journal_valid_size_;
  ++seq_;
  ++entries_since_manifest_;
  return Status::Ok();
}

Status SessionStore::WriteManifest() {
  nlohmann::json manifest = SessionHeaderToJson(header_);
  manifest["format"] = kFormatName;
  manifest["schema_version"] = kSessionSchemaVersion;
  manifest["journal_seq"] = seq_;
  manifest["updated"] = UtcNowIso8601();
  nlohmann::json shots = nlohmann::json::array();
  for (const ShotRecord& shot : shots_) shots.push_back(ShotRecordToJson(shot));
  manifest["shots"] = std::move(shots);
  StatusOr<std::string> dumped = DumpJson(manifest, 2, JoinPath(dir_, kManifestName));
  if (!dumped.ok()) return dumped.status();
  const std::string text = *dumped + "\n";
  std::vector<uint8_t> data(text.begin(), text.end());
  VS_RETURN_IF_ERROR(WriteFileAtomically(dir_, dir_fd_, kManifestName, data, SessionWriteStep::kManifestWrite));
  entries_since_manifest_ = 0;
  return Status::Ok();
}

StatusOr<std::unique_ptr<SessionStore>> SessionStore::Create(const std::string& dir, SessionHeader header,
                                                             const SessionStoreOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  // Before anything is created: a header that could not be written or read back.
  VS_RETURN_IF_ERROR(CheckHeaderForWrite(header));
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return WriteError(ec.value(), dir, dir);
  std::unique_ptr<SessionStore> store(new SessionStore());
  store->dir_ = dir;
  store->options_ = options;
  VS_RETURN_IF_ERROR(store->Lock());
  if (Exists(dir))
    return Status(StatusCode::kFailedPrecondition, dir + " already holds a session; open it to continue it");
  // A creation interrupted before session.json existed leaves at most an
  // empty journal and an empty shots/ folder: those may be reused.
  std::string journal;
  const std::string journal_path = JoinPath(dir, kJournalName);
  const int journal_err = ReadFile(journal_path, &journal);
  if (journal_err != 0 && journal_err != ENOENT)
    return Status(StatusCode::kCorrupt, ReadErrorText(journal_err, journal_path));
  if (!journal.empty())
    return Status(StatusCode::kCorrupt, dir + " has a journal but no session.json: it is damaged; restore "
                                              "session.json or choose another --session directory");
  const std::string shots_dir = JoinPath(dir, kShotsDir);
  for (const std::string& name : ListDir(shots_dir)) {
    if (EndsWith(name, kTempSuffix)) {
      ::unlink(JoinPath(shots_dir, name).c_str());
    } else {
      return Status(StatusCode::kCorrupt, shots_dir + " holds files but " + dir +
                                              " has no session.json; choose another --session directory");
    }
  }
  ::unlink(JoinPath(dir, std::string(kManifestName) + kTempSuffix).c_str());
  if (::mkdir(shots_dir.c_str(), 0755) != 0 && errno != EEXIST) return WriteError(errno, shots_dir, dir);
  VS_RETURN_IF_ERROR(store->OpenFolders());

  VS_RETURN_IF_ERROR(store->OpenJournal(0));
  if (::ftruncate(store->journal_fd_, 0) != 0 || ::fsync(store->journal_fd_) != 0)
    return WriteError(errno, journal_path, dir);
  store->journal_file_size_ = 0;
  if (::fsync(store->dir_fd_) != 0) return WriteError(errno, dir, dir);
  // Parent folder, so the new session folder itself survives a crash.
  std::filesystem::path parent = std::filesystem::absolute(dir, ec).parent_path();
  if (!ec) (void)FsyncDirPath(parent.string());

  if (header.created.empty()) header.created = UtcNowIso8601();
  store->header_ = std::move(header);
  VS_RETURN_IF_ERROR(store->WriteManifest());
  return store;
}

StatusOr<std::unique_ptr<SessionStore>> SessionStore::Open(const std::string& dir, const SessionStoreOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  if (!IsDirectory(dir))
    return Status(StatusCode::kNotFound, dir + " does not exist; record a session into it first");
  if (!Exists(dir))
    return Status(StatusCode::kNotFound, dir + " is not a viewsphere session (no session.json); "
                                               "record one with 'viewsphere record'");
  std::unique_ptr<SessionStore> store(new SessionStore());
  store->dir_ = dir;
  store->options_ = options;
  VS_RETURN_IF_ERROR(store->Lock());
  LoadedSession loaded = LoadSession(dir, options.verify);
  VS_RETURN_IF_ERROR(loaded.snapshot.status());

  const std::string shots_dir = JoinPath(dir, kShotsDir);
  if (::mkdir(shots_dir.c_str(), 0755) != 0 && errno != EEXIST) return WriteError(errno, shots_dir, dir);
  VS_RETURN_IF_ERROR(store->OpenFolders());

  // Never-acknowledged leftovers of interrupted writes.
  const std::string shots_prefix = std::string(kShotsDir) + "/";
  for (const std::vector<std::string>* files : {&loaded.temp_files, &loaded.orphan_files})
    for (const std::string& rel : *files) {
      const bool in_shots = rel.rfind(shots_prefix, 0) == 0;
      const std::string name = in_shots ? rel.substr(shots_prefix.size()) : rel;
      if (::unlinkat(in_shots ? store->shots_dir_fd_ : store->dir_fd_, name.c_str(), 0) == 0)
        store->recovery_notes_.push_back("removed " + EscapeNonUtf8(rel) + " (left over from an interrupted save)");
    }
  if (!loaded.temp_files.empty() || !loaded.orphan_files.empty()) {
    (void)::fsync(store->dir_fd_);
    (void)::fsync(store->shots_dir_fd_);
  }
  for (const SessionProblem& p : loaded.snapshot.problems)
    if (p.kind == SessionProblemKind::kTornJournalTail)
      store->recovery_notes_.push_back("ignored an incomplete last line of journal.jsonl (an interrupted save "
                                       "that was never acknowledged)");

  VS_RETURN_IF_ERROR(store->OpenJournal(loaded.journal_valid_size));
  if (!loaded.journal_exists) (void)::fsync(store->dir_fd_);
  SessionSnapshot& snap = loaded.snapshot;
  store->header_ = std::move(snap.header);
  store->shots_ = std::move(snap.shots);
  store->seq_ = snap.journal_seq;
  store->entries_since_manifest_ = snap.journal_seq - snap.manifest_seq;
  store->next_id_ = store->shots_.empty() ? 1 : store->shots_.back().id + 1;
  return store;
}

StatusOr<std::unique_ptr<SessionStore>> SessionStore::OpenOrCreate(const std::string& dir, SessionHeader header,
                                                                   const SessionStoreOptions& options, bool* created) {
  bool exists = Exists(dir);
  if (created) *created = !exists;
  if (exists) return Open(dir, options);
  return Create(dir, std::move(header), options);
}

StatusOr<ExifInfo> SessionStore::ShotExif(const ShotInput& input, int width, int height) const {
  ExifInfo exif;
  const std::optional<ExifInfo>& source = input.source_exif;
  const bool source_focal = source && (source->focal_length_mm || source->focal_length_35mm);
  // Intrinsics that were themselves read from EXIF do not override each
  // replayed file's own EXIF (a folder may mix cameras or zoom settings).
  const bool intrinsics_from_exif = header_.intrinsics && header_.intrinsics->source.rfind("exif", 0) == 0;
  if (source) {
    exif.make = source->make;
    exif.model = source->model;
    exif.exposure_time_s = source->exposure_time_s;
    exif.iso = source->iso;
    exif.datetime_original = source->datetime_original;
    exif.subject_distance_m = source->subject_distance_m;
  }
  if (header_.intrinsics && !(source_focal && intrinsics_from_exif)) {
    CameraIntrinsics k = *header_.intrinsics;  // Check()ed when the header was set or read
    if (k.width != width || k.height != height) {
      k = k.Scaled(width, height);
      if (Status check = k.Check(); !check.ok())
        return Status(StatusCode::kInvalidArgument,
                      "the session's intrinsics do not scale to the " + std::to_string(width) + "x" +
                          std::to_string(height) + " shot: " + check.message());
    }
    double pitch = header_.camera.pixel_pitch_um > 0 ? header_.camera.pixel_pitch_um : 2.0;
    ExifInfo prior = ExifForIntrinsics(k, pitch);
    // Make/Model from the prior keep COLMAP from sharing one camera between
    // different intrinsics.
    if (prior.make) exif.make = prior.make;
    if (prior.model) exif.model = prior.model;
    exif.focal_length_mm = prior.focal_length_mm;
    exif.focal_length_35mm = prior.focal_length_35mm;
    exif.focal_plane_x_resolution = prior.focal_plane_x_resolution;
    exif.focal_plane_y_resolution = prior.focal_plane_y_resolution;
    exif.focal_plane_resolution_unit = prior.focal_plane_resolution_unit;
  } else if (source) {
    exif.focal_length_mm = source->focal_length_mm;
    exif.focal_length_35mm = source->focal_length_35mm;
    exif.focal_plane_x_resolution = source->focal_plane_x_resolution;
    exif.focal_plane_y_resolution = source->focal_plane_y_resolution;
    exif.focal_plane_resolution_unit = source->focal_plane_resolution_unit;
  }
  if (!exif.make) exif.make = header_.camera.backend.empty() ? std::string("viewsphere") : header_.camera.backend;
  if (!exif.model && !header_.camera.model.empty()) exif.model = header_.camera.model;
  exif.pixel_x_dimension = width;
  exif.pixel_y_dimension = height;
  if (input.subject_distance_m && std::isfinite(*input.subject_distance_m) && *input.subject_distance_m >= 0)
    exif.subject_distance_m = input.subject_distance_m;
  if (!exif.datetime_original) exif.datetime_original = ExifNow();
  return exif;
}

Status SessionStore::AddShot(const ShotInput& input, ShotRecord* saved) {
  VS_CHECK_MSG(!closed_, "AddShot on a closed session");
  if (input.image.empty() || input.image.depth() != CV_8U ||
      (input.image.channels() != 1 && input.image.channels() != 3))
    return Status(StatusCode::kInvalidArgument, "shot image must be 8-bit BGR or gray and not empty");
  // Text that goes into the journal and session.json must be UTF-8.
  if (!IsValidUtf8(input.source_name)) return NotUtf8("the name of the replayed file", input.source_name);
  if (!IsValidUtf8(input.reason)) return NotUtf8("the shot's reason", input.reason);
  if (!IsValidUtf8(input.quality.verdict)) return NotUtf8("the shot's quality verdict", input.quality.verdict);
  if (next_id_ > kMaxShotId)
    return Status(StatusCode::kFailedPrecondition, "session " + dir_ + " holds the most shots a session can (" +
                                                       std::to_string(kMaxShotId) + "); start a new session");
  if (entries_since_manifest_ >= static_cast<uint64_t>(options_.checkpoint_every)) VS_RETURN_IF_ERROR(WriteManifest());

  ShotRecord shot;
  shot.id = next_id_;
  shot.file = ShotFileName(shot.id);
  shot.timestamp_ns = input.timestamp_ns;
  shot.saved_at = UtcNowIso8601();
  shot.width = input.image.cols;
  shot.height = input.image.rows;
  shot.quality = input.quality;
  shot.status = input.status;
  shot.reason = input.reason;
  shot.source_name = input.source_name;
  shot.subject_distance_m = input.subject_distance_m;

  std::vector<uint8_t> encoded;
  try {
    if (!cv::imencode(".jpg", input.image, encoded, {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality}))
      return Status(StatusCode::kInternal, "JPEG encoding of " + shot.file + " failed");
    StatusOr<ExifInfo> exif = ShotExif(input, shot.width, shot.height);
    if (!exif.ok()) return exif.status();
    VS_RETURN_IF_ERROR(WriteExifToBuffer(*exif, &encoded, shot.file));
  } catch (const std::exception& e) {
    return Status(StatusCode::kInternal, "encoding " + shot.file + " failed: " + e.what());
  }
  if (encoded.size() > kMaxShotFileBytes)
    return Status(StatusCode::kInvalidArgument, "the JPEG of " + shot.file + " would be " +
                                                    std::to_string(encoded.size()) + " bytes, more than the " +
                                                    SizeText(kMaxShotFileBytes) + " a shot file may be; lower "
                                                    "the resolution or the JPEG quality");
  shot.bytes = encoded.size();
  shot.checksum = Fnv1a64Hex(encoded.data(), encoded.size());

  const std::string shots_dir = JoinPath(dir_, kShotsDir);
  const std::string name = shot.file.substr(std::strlen(kShotsDir) + 1);
  Status written = WriteFileAtomically(shots_dir, shots_dir_fd_, name, encoded, SessionWriteStep::kShotWrite);
  if (!written.ok()) {
    ::unlinkat(shots_dir_fd_, name.c_str(), 0);  // renamed but not fsynced into the folder: not acknowledged
    return written;
  }

  nlohmann::json entry = {{"seq", seq_ + 1}, {"op", "shot"}, {"shot", ShotRecordToJson(shot)}};
  Status journaled = AppendJournal(entry);
  if (!journaled.ok()) {
    // Without its journal line the file is not part of the session; remove it
    // unless the line could not be rolled back (then the file must stay).
    if (journal_file_size_ == journal_valid_size_) ::unlinkat(shots_dir_fd_, name.c_str(), 0);
    return journaled;
  }
  shots_.push_back(shot);
  next_id_ = shot.id + 1;
  if (saved) *saved = shot;
  return Status::Ok();
}

Status SessionStore::UpdateShotStatus(int id, ShotStatus status, const std::string& reason) {
  VS_CHECK_MSG(!closed_, "UpdateShotStatus on a closed session");
  auto it = std::find_if(shots_.begin(), shots_.end(), [id](const ShotRecord& s) { return s.id == id; });
  if (it == shots_.end())
    return Status(StatusCode::kNotFound, "session " + dir_ + " has no shot " + std::to_string(id));
  if (!IsValidUtf8(reason)) return NotUtf8("the reason for shot " + std::to_string(id), reason);
  if (entries_since_manifest_ >= static_cast<uint64_t>(options_.checkpoint_every)) VS_RETURN_IF_ERROR(WriteManifest());
  nlohmann::json entry = {{"seq", seq_ + 1}, {"op", "status"}, {"id", id}, {"status", ShotStatusName(status)},
                          {"reason", reason}};
  VS_RETURN_IF_ERROR(AppendJournal(entry));
  it->status = status;
  it->reason = reason;
  return Status::Ok();
}

Status SessionStore::SetHeader(const SessionHeader& header) {
  VS_CHECK_MSG(!closed_, "SetHeader on a closed session");
  SessionHeader previous = header_;
  header_ = header;
  if (header_.created.empty()) header_.created = previous.created;
  if (Status check = CheckHeaderForWrite(header_); !check.ok()) {
    header_ = std::move(previous);
    return check;
  }
  Status status = WriteManifest();
  if (!status.ok()) header_ = std::move(previous);
  return status;
}

Status SessionStore::Checkpoint() {
  VS_CHECK_MSG(!closed_, "Checkpoint on a closed session");
  return WriteManifest();
}

Status SessionStore::Close() {
  if (closed_ || lock_fd_ < 0) {
    closed_ = true;
    for (int* fd : {&journal_fd_, &shots_dir_fd_, &dir_fd_})
      if (*fd >= 0) ::close(std::exchange(*fd, -1));
    return Status::Ok();
  }
  Status status;
  if (entries_since_manifest_ > 0 && dir_fd_ >= 0 && journal_fd_ >= 0) {
    status = WriteManifest();
    if (!status.ok())
      status = Status(status.code(), status.message() + "; every shot is kept in journal.jsonl and session.json "
                                                        "is brought up to date the next time the session is opened");
  }
  for (int* fd : {&journal_fd_, &shots_dir_fd_, &dir_fd_, &lock_fd_})
    if (*fd >= 0) ::close(std::exchange(*fd, -1));
  closed_ = true;
  return status;
}

}  // namespace viewsphere
