#include "capture/session_store.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <set>
#include <utility>

#include <opencv2/imgcodecs.hpp>

namespace viewsphere {

namespace {

constexpr const char* kManifestName = "session.json";
constexpr const char* kJournalName = "journal.jsonl";
constexpr const char* kLockName = ".lock";
constexpr const char* kShotsDir = "shots";
constexpr const char* kTempSuffix = ".tmp";
constexpr const char* kFormatName = "viewsphere-session";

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

// Turns an errno from writing `path` into a Status that says what to do.
Status WriteError(int err, const std::string& path, const std::string& session_dir) {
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

// Reads a whole file; returns 0 or an errno.
int ReadFile(const std::string& path, std::string* out) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return errno;
  out->clear();
  char buf[1 << 16];
  for (;;) {
    ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n < 0) {
      if (errno == EINTR) continue;
      int err = errno;
      ::close(fd);
      return err;
    }
    if (n == 0) break;
    out->append(buf, static_cast<size_t>(n));
  }
  ::close(fd);
  return 0;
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

// Id of a shot file name "NNNN.jpg" (4+ digits), or 0.
int ShotIdFromName(const std::string& name) {
  if (!EndsWith(name, ".jpg")) return 0;
  std::string digits = name.substr(0, name.size() - 4);
  if (digits.size() < 4 || digits.size() > 9) return 0;
  for (char c : digits)
    if (c < '0' || c > '9') return 0;
  return std::stoi(digits);
}

// ---- JSON ------------------------------------------------------------------

nlohmann::json ControlValueToJson(const ControlValue& value) {
  return std::visit([](const auto& v) { return nlohmann::json(v); }, value);
}

ControlValue ControlValueFromJson(const nlohmann::json& j) {
  if (j.is_boolean()) return j.get<bool>();
  if (j.is_number_integer()) return j.get<int64_t>();
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) return j.get<std::string>();
  throw std::runtime_error("control value " + j.dump() + " is not a bool, number or string");
}

CameraIntrinsics IntrinsicsFromJson(const nlohmann::json& j) {
  CameraIntrinsics k;
  k.model = j.at("model").get<std::string>();
  k.width = j.at("width").get<int>();
  k.height = j.at("height").get<int>();
  k.params = j.at("params").get<std::vector<double>>();
  k.source = j.value("source", std::string());
  return k;
}

SessionHeader HeaderFromJson(const nlohmann::json& j) {
  SessionHeader h;
  h.created = j.at("created").get<std::string>();
  const nlohmann::json& cam = j.at("camera");
  h.camera.uri = cam.at("uri").get<std::string>();
  h.camera.backend = cam.value("backend", std::string());
  h.camera.model = cam.value("model", std::string());
  h.camera.serial = cam.value("serial", std::string());
  h.camera.pixel_pitch_um = cam.value("pixel_pitch_um", 0.0);
  if (j.contains("intrinsics") && !j.at("intrinsics").is_null()) h.intrinsics = IntrinsicsFromJson(j.at("intrinsics"));
  if (j.contains("locked_controls"))
    for (const auto& [name, value] : j.at("locked_controls").items()) h.locked_controls[name] = ControlValueFromJson(value);
  if (j.contains("options")) h.options = j.at("options");
  return h;
}

ShotRecord ShotFromJson(const nlohmann::json& j) {
  ShotRecord s;
  s.id = j.at("id").get<int>();
  s.file = j.at("file").get<std::string>();
  s.timestamp_ns = j.value("timestamp_ns", int64_t{0});
  s.saved_at = j.value("saved_at", std::string());
  s.width = j.at("width").get<int>();
  s.height = j.at("height").get<int>();
  if (j.contains("quality")) {
    const nlohmann::json& q = j.at("quality");
    s.quality.verdict = q.value("verdict", std::string("accept"));
    s.quality.sharpness = q.value("sharpness", 0.0);
    s.quality.relative_sharpness = q.value("relative_sharpness", 1.0);
    s.quality.clipped_high = q.value("clipped_high", 0.0);
    s.quality.clipped_low = q.value("clipped_low", 0.0);
    s.quality.motion_px = q.value("motion_px", 0.0);
  }
  std::string status = j.at("status").get<std::string>();
  std::optional<ShotStatus> parsed = ParseShotStatus(status);
  if (!parsed) throw std::runtime_error("unknown shot status '" + status + "'");
  s.status = *parsed;
  s.reason = j.value("reason", std::string());
  s.source_name = j.value("source_name", std::string());
  if (j.contains("subject_distance_m") && !j.at("subject_distance_m").is_null())
    s.subject_distance_m = j.at("subject_distance_m").get<double>();
  s.bytes = j.at("bytes").get<uint64_t>();
  s.checksum = j.at("checksum").get<std::string>();
  if (s.id <= 0) throw std::runtime_error("shot id " + std::to_string(s.id) + " is not positive");
  if (s.file != ShotFileName(s.id))
    throw std::runtime_error("shot " + std::to_string(s.id) + " names file '" + s.file + "', expected " +
                             ShotFileName(s.id));
  return s;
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

void AddProblem(SessionSnapshot* s, SessionProblemKind kind, std::string file, std::string message,
                bool fatal = true) {
  s->problems.push_back(SessionProblem{kind, std::move(file), std::move(message), fatal});
}

// Applies one journal entry to `shots` (keyed by id). Throws with a message on a bad entry.
void ApplyEntry(const nlohmann::json& entry, std::map<int, ShotRecord>* shots) {
  std::string op = entry.at("op").get<std::string>();
  if (op == "shot") {
    ShotRecord shot = ShotFromJson(entry.at("shot"));
    if (shots->count(shot.id)) throw std::runtime_error("adds shot " + std::to_string(shot.id) + " a second time");
    (*shots)[shot.id] = shot;
  } else if (op == "status") {
    int id = entry.at("id").get<int>();
    auto it = shots->find(id);
    if (it == shots->end()) throw std::runtime_error("sets the status of unknown shot " + std::to_string(id));
    std::string name = entry.at("status").get<std::string>();
    std::optional<ShotStatus> status = ParseShotStatus(name);
    if (!status) throw std::runtime_error("unknown shot status '" + name + "'");
    it->second.status = *status;
    it->second.reason = entry.value("reason", std::string());
  } else {
    throw std::runtime_error("unknown operation '" + op + "'");
  }
}

bool SameShot(const ShotRecord& a, const ShotRecord& b) {
  return a.id == b.id && a.file == b.file && a.bytes == b.bytes && a.checksum == b.checksum &&
         a.width == b.width && a.height == b.height && a.status == b.status && a.reason == b.reason;
}

void CheckShotFile(const std::string& dir, const ShotRecord& shot, SessionSnapshot* snap) {
  const std::string path = JoinPath(dir, shot.file);
  std::string data;
  int err = ReadFile(path, &data);
  if (err == ENOENT) {
    AddProblem(snap, SessionProblemKind::kMissingShot, shot.file,
               "shot " + std::to_string(shot.id) + " is missing: " + path +
                   " does not exist; restore it from a backup or record the session again");
    return;
  }
  if (err != 0) {
    AddProblem(snap, SessionProblemKind::kMissingShot, shot.file,
               "cannot read " + path + ": " + std::strerror(err) + "; check the disk and permissions");
    return;
  }
  // Decoding first tells garbage apart from a file that was merely cut or
  // edited. Reduced decoding reads every entropy-coded block at a fraction
  // of the cost.
  cv::Mat decoded = cv::imdecode(cv::Mat(1, static_cast<int>(data.size()), CV_8UC1, data.data()),
                                 cv::IMREAD_REDUCED_GRAYSCALE_8);
  if (decoded.empty()) {
    AddProblem(snap, SessionProblemKind::kUndecodableShot, shot.file,
               path + " does not decode as a JPEG image; restore it from a backup");
    return;
  }
  if (data.size() != shot.bytes) {
    AddProblem(snap, SessionProblemKind::kShotMismatch, shot.file,
               path + " has " + std::to_string(data.size()) + " bytes but " + std::to_string(shot.bytes) +
                   " were saved: it was truncated or replaced; restore it from a backup");
    return;
  }
  const auto* bytes = reinterpret_cast<const uint8_t*>(data.data());
  if (Fnv1a64Hex(bytes, data.size()) != shot.checksum)
    AddProblem(snap, SessionProblemKind::kShotMismatch, shot.file,
               path + " differs from what was saved (checksum mismatch): it was modified or damaged; "
                      "restore it from a backup");
}

LoadedSession LoadSession(const std::string& dir) {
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
      AddProblem(&snap, SessionProblemKind::kBadManifest, kManifestName,
                 "cannot read " + manifest_path + ": " + std::strerror(err));
    return loaded;
  }

  // The manifest is read before the journal: the journal only grows, so it
  // then covers at least what the manifest was written from.
  std::map<int, ShotRecord> manifest_shots;
  try {
    nlohmann::json manifest = nlohmann::json::parse(manifest_text);
    if (!manifest.is_object() || manifest.value("format", std::string()) != kFormatName) {
      AddProblem(&snap, SessionProblemKind::kUnknownSchema, kManifestName,
                 manifest_path + " is not a viewsphere session manifest (no \"format\": \"" + kFormatName + "\")");
      return loaded;
    }
    snap.schema_version = manifest.at("schema_version").get<int>();
    if (snap.schema_version != kSessionSchemaVersion) {
      AddProblem(&snap, SessionProblemKind::kUnknownSchema, kManifestName,
                 manifest_path + " has schema version " + std::to_string(snap.schema_version) +
                     "; this viewsphere reads version " + std::to_string(kSessionSchemaVersion) +
                     (snap.schema_version > kSessionSchemaVersion ? ": update viewsphere" : ""));
      return loaded;
    }
    snap.manifest_seq = manifest.at("journal_seq").get<uint64_t>();
    snap.header = HeaderFromJson(manifest);
    for (const nlohmann::json& j : manifest.at("shots")) {
      ShotRecord shot = ShotFromJson(j);
      if (manifest_shots.count(shot.id)) throw std::runtime_error("shot " + std::to_string(shot.id) + " is listed twice");
      manifest_shots[shot.id] = shot;
    }
  } catch (const std::exception& e) {
    AddProblem(&snap, SessionProblemKind::kBadManifest, kManifestName,
               manifest_path + " is damaged (" + e.what() + "); restore it from a backup");
    return loaded;
  }

  // Journal: complete lines are acknowledged entries; a torn last line is not.
  std::string journal;
  err = ReadFile(journal_path, &journal);
  loaded.journal_exists = err == 0;
  if (err != 0 && err != ENOENT) {
    AddProblem(&snap, SessionProblemKind::kBadJournal, kJournalName,
               "cannot read " + journal_path + ": " + std::strerror(err));
    return loaded;
  }
  loaded.journal_file_size = journal.size();
  std::vector<std::pair<size_t, nlohmann::json>> entries;  // (end offset, entry)
  size_t pos = 0;
  int line_number = 0;
  while (pos < journal.size()) {
    ++line_number;
    size_t nl = journal.find('\n', pos);
    bool terminated = nl != std::string::npos;
    size_t end = terminated ? nl + 1 : journal.size();
    bool last = end >= journal.size();
    nlohmann::json entry = nlohmann::json::parse(journal.begin() + static_cast<std::ptrdiff_t>(pos),
                                                 journal.begin() + static_cast<std::ptrdiff_t>(terminated ? nl : end),
                                                 nullptr, false);
    bool valid = terminated && !entry.is_discarded() && entry.is_object() && entry.contains("seq") &&
                 entry["seq"].is_number_unsigned();
    if (!valid) {
      if (last) {
        AddProblem(&snap, SessionProblemKind::kTornJournalTail, kJournalName,
                   journal_path + " ends in an incomplete line (an interrupted save, never acknowledged); "
                                  "it is ignored and removed on the next recording",
                   false);
        break;
      }
      AddProblem(&snap, SessionProblemKind::kBadJournal, kJournalName,
                 journal_path + " line " + std::to_string(line_number) +
                     " is damaged; restore the journal from a backup");
      return loaded;
    }
    uint64_t seq = entry["seq"].get<uint64_t>();
    if (seq != entries.size() + 1) {
      AddProblem(&snap, SessionProblemKind::kBadJournal, kJournalName,
                 journal_path + " line " + std::to_string(line_number) + " has entry number " + std::to_string(seq) +
                     ", expected " + std::to_string(entries.size() + 1) + "; restore the journal from a backup");
      return loaded;
    }
    entries.emplace_back(end, std::move(entry));
    pos = end;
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
                 journal_path + " entry " + std::to_string(i + 1) + " " + e.what() +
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
    CheckShotFile(dir, shot, &snap);
  }

  // Leftovers of interrupted writes.
  for (const std::string& name : ListDir(dir))
    if (EndsWith(name, kTempSuffix)) loaded.temp_files.push_back(name);
  const std::string shots_dir = JoinPath(dir, kShotsDir);
  for (const std::string& name : ListDir(shots_dir)) {
    std::string rel = std::string(kShotsDir) + "/" + name;
    if (EndsWith(name, kTempSuffix)) {
      loaded.temp_files.push_back(rel);
    } else if (int id = ShotIdFromName(name); id > 0 && !acknowledged.count(id)) {
      loaded.orphan_files.push_back(rel);
    }
  }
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
  }
  return "unknown";
}

std::optional<ShotStatus> ParseShotStatus(const std::string& name) {
  for (ShotStatus s : {ShotStatus::kCaptured, ShotStatus::kRejected, ShotStatus::kRegistered, ShotStatus::kFailed})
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

SessionSnapshot VerifySession(const std::string& dir) { return LoadSession(dir).snapshot; }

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
  const std::string path = JoinPath(dir_, kLockName);
  lock_fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0) return WriteError(errno, path, dir_);
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    int err = errno;
    std::string pid;
    char buf[32] = {};
    if (::pread(lock_fd_, buf, sizeof(buf) - 1, 0) > 0) pid = std::string(buf).substr(0, std::string(buf).find('\n'));
    ::close(lock_fd_);
    lock_fd_ = -1;
    if (err == EWOULDBLOCK)
      return Status(StatusCode::kBusy, "session " + dir_ + " is being written by another recorder" +
                                           (pid.empty() ? std::string() : " (pid " + pid + ")") +
                                           "; stop it first or choose another --session directory");
    return Status(StatusCode::kIoError, "cannot lock " + path + ": " + std::strerror(err));
  }
  // The holder's pid, only for the message above.
  std::string pid = std::to_string(::getpid()) + "\n";
  if (::ftruncate(lock_fd_, 0) == 0) (void)!::pwrite(lock_fd_, pid.data(), pid.size(), 0);
  return Status::Ok();
}

Status SessionStore::WriteFileAtomically(const std::string& dir_path, int dir_fd, const std::string& name,
                                         const std::vector<uint8_t>& data, SessionWriteStep first_step) {
  const auto step = [first_step](int i) { return static_cast<SessionWriteStep>(static_cast<int>(first_step) + i); };
  const std::string final_path = JoinPath(dir_path, name);
  const std::string temp_path = final_path + kTempSuffix;
  int fd = ::open(temp_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return WriteError(errno, temp_path, dir_);
  const auto fail = [&](int err, const std::string& path) {
    if (fd >= 0) ::close(fd);
    ::unlink(temp_path.c_str());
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
  if (::rename(temp_path.c_str(), final_path.c_str()) != 0) return fail(errno, final_path);

  // After the rename the new file is in place; a failing directory fsync
  // leaves it there but unacknowledged (the caller does not journal it).
  if (int err = Inject(step(3), dir_path)) return WriteError(err, dir_path, dir_);
  if (::fsync(dir_fd) != 0) return WriteError(errno, dir_path, dir_);
  return Status::Ok();
}

Status SessionStore::OpenJournal(uint64_t valid_size) {
  const std::string path = JoinPath(dir_, kJournalName);
  journal_fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (journal_fd_ < 0) return WriteError(errno, path, dir_);
  struct stat st{};
  if (::fstat(journal_fd_, &st) != 0) return WriteError(errno, path, dir_);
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
  const std::string line = entry.dump() + "\n";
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
  std::string text = manifest.dump(2) + "\n";
  std::vector<uint8_t> data(text.begin(), text.end());
  VS_RETURN_IF_ERROR(WriteFileAtomically(dir_, dir_fd_, kManifestName, data, SessionWriteStep::kManifestWrite));
  entries_since_manifest_ = 0;
  return Status::Ok();
}

StatusOr<std::unique_ptr<SessionStore>> SessionStore::Create(const std::string& dir, SessionHeader header,
                                                             const SessionStoreOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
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
  if (ReadFile(JoinPath(dir, kJournalName), &journal) == 0 && !journal.empty())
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
  store->dir_fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  store->shots_dir_fd_ = ::open(shots_dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (store->dir_fd_ < 0 || store->shots_dir_fd_ < 0) return WriteError(errno, dir, dir);

  const std::string journal_path = JoinPath(dir, kJournalName);
  VS_RETURN_IF_ERROR(store->OpenJournal(0));
  if (::ftruncate(store->journal_fd_, 0) != 0 || ::fsync(store->journal_fd_) != 0)
    return WriteError(errno, journal_path, dir);
  store->journal_file_size_ = 0;
  if (::fsync(store->dir_fd_) != 0) return WriteError(errno, dir, dir);
  // Parent folder, so the new session folder itself survives a crash.
  std::filesystem::path parent = std::filesystem::absolute(dir).parent_path();
  (void)FsyncDirPath(parent.string());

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
  LoadedSession loaded = LoadSession(dir);
  VS_RETURN_IF_ERROR(loaded.snapshot.status());

  const std::string shots_dir = JoinPath(dir, kShotsDir);
  if (::mkdir(shots_dir.c_str(), 0755) != 0 && errno != EEXIST) return WriteError(errno, shots_dir, dir);
  store->dir_fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  store->shots_dir_fd_ = ::open(shots_dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (store->dir_fd_ < 0 || store->shots_dir_fd_ < 0) return WriteError(errno, dir, dir);

  // Never-acknowledged leftovers of interrupted writes.
  for (const std::vector<std::string>* files : {&loaded.temp_files, &loaded.orphan_files})
    for (const std::string& rel : *files) {
      if (::unlink(JoinPath(dir, rel).c_str()) == 0)
        store->recovery_notes_.push_back("removed " + rel + " (left over from an interrupted save)");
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

ExifInfo SessionStore::ShotExif(const ShotInput& input, int width, int height) const {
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
    CameraIntrinsics k = *header_.intrinsics;
    if (k.width != width || k.height != height) k = k.Scaled(width, height);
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
  if (input.subject_distance_m) exif.subject_distance_m = input.subject_distance_m;
  if (!exif.datetime_original) exif.datetime_original = ExifNow();
  return exif;
}

Status SessionStore::AddShot(const ShotInput& input, ShotRecord* saved) {
  VS_CHECK_MSG(!closed_, "AddShot on a closed session");
  if (input.image.empty() || input.image.depth() != CV_8U ||
      (input.image.channels() != 1 && input.image.channels() != 3))
    return Status(StatusCode::kInvalidArgument, "shot image must be 8-bit BGR or gray and not empty");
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
  if (!cv::imencode(".jpg", input.image, encoded, {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality}))
    return Status(StatusCode::kInternal, "JPEG encoding of " + shot.file + " failed");
  VS_RETURN_IF_ERROR(WriteExifToBuffer(ShotExif(input, shot.width, shot.height), &encoded, shot.file));
  shot.bytes = encoded.size();
  shot.checksum = Fnv1a64Hex(encoded.data(), encoded.size());

  const std::string shots_dir = JoinPath(dir_, kShotsDir);
  const std::string name = shot.file.substr(std::strlen(kShotsDir) + 1);
  Status written = WriteFileAtomically(shots_dir, shots_dir_fd_, name, encoded, SessionWriteStep::kShotWrite);
  const std::string final_path = JoinPath(dir_, shot.file);
  if (!written.ok()) {
    ::unlink(final_path.c_str());  // renamed but not fsynced into the folder: not acknowledged
    return written;
  }

  nlohmann::json entry = {{"seq", seq_ + 1}, {"op", "shot"}, {"shot", ShotRecordToJson(shot)}};
  Status journaled = AppendJournal(entry);
  if (!journaled.ok()) {
    // Without its journal line the file is not part of the session; remove it
    // unless the line could not be rolled back (then the file must stay).
    if (journal_file_size_ == journal_valid_size_) ::unlink(final_path.c_str());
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
