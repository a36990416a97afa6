// Crash-safe session store: a folder holding the shots of one capture session.
//
//   DIR/session.json    manifest (camera, intrinsics, locked controls, shots),
//                       rewritten atomically at checkpoints
//   DIR/journal.jsonl   one JSON line per change, fsynced; a shot is
//                       acknowledged only once its line is on disk
//   DIR/shots/NNNN.jpg  the shots, JPEG with EXIF (focal prior for COLMAP)
//   DIR/.lock           flock()ed by the one writer
//
// Every file is written to a temporary name in the same directory, fsynced,
// renamed and the directory fsynced, so a crash at any moment leaves either
// the old or the new file, never half of one. Opening a session reads
// session.json, replays the journal lines written after it and ignores a
// torn last line (it was never acknowledged).
//
// What counts as damage, and what the store does about bad input:
//  - A journal line is acknowledged once all of it, its newline included, is
//    on disk. Only an UNTERMINATED last line (an interrupted append, or the
//    zeroed tail a crash can leave) is torn and ignored; a newline-terminated
//    line that does not parse is damage (kBadJournal, fatal). Opening removes
//    only files the store itself writes and never acknowledged: temp files and
//    the one shot file of an interrupted save (the id after the last
//    acknowledged one); any other unknown shot file is kept and the session
//    refused, so no saved shot is ever deleted because of damage.
//  - Text in session.json and journal.jsonl is UTF-8. Names are checked where
//    they enter (Create, SetHeader, AddShot, UpdateShotStatus): text that is
//    not UTF-8 (e.g. a replayed file b"img\xff.jpg") is refused with
//    kInvalidArgument naming it with its bad bytes as \xNN and asking to rename
//    it; nothing is written then. The session folder's own name is never
//    written into the files, so it may be any bytes. Problem messages and
//    file names in SessionProblem are escaped the same way.
//  - Every value read from session.json or the journal is type- and
//    range-checked (intrinsics with CameraIntrinsics::Check(), the options the
//    recorder and the commands write under "options" and "options.app");
//    a bad one is a fatal kBadManifest/kBadJournal naming the file and the
//    field ("shots[1].width"). Headers are checked the same way before they
//    are written, so whatever the store writes it can read back.
//  - Shot files are stat()ed before they are read: empty ones are
//    kUndecodableShot, ones over kMaxShotFileBytes kShotMismatch (not read).
//  - session.json, journal.jsonl, .lock, shots/ and the temp files are never
//    followed as symbolic links (O_NOFOLLOW): a planted link is an error
//    naming the file, and nothing is written through it.
//  - No public function throws because of what is on disk; reading a
//    session reports every failure as a SessionProblem.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "capture/controls.h"
#include "capture/exif.h"
#include "capture/intrinsics.h"
#include "capture/status.h"

namespace viewsphere {

// Version of the session.json / journal.jsonl layout this code writes and reads.
inline constexpr int kSessionSchemaVersion = 1;

// Largest shot file the store writes or reads. A JPEG of a 100-megapixel
// frame at quality 100 is ~60 MiB, so a larger file is not a shot; it is
// reported without being read into memory (and cv::imdecode takes an int size).
inline constexpr uint64_t kMaxShotFileBytes = uint64_t{1} << 30;  // 1 GiB

// True when `text` is well-formed UTF-8 (no overlong forms, no surrogates).
bool IsValidUtf8(std::string_view text);
// `text` with every byte that is not part of well-formed UTF-8 written as
// \xNN (lowercase hex): "img\xff.jpg". Valid UTF-8 is returned unchanged.
std::string EscapeNonUtf8(std::string_view text);

// The camera that recorded the session.
struct SessionCamera {
  std::string uri;              // as given to --camera, e.g. "aravis:Fake_1"
  std::string backend;          // scheme, e.g. "aravis"
  std::string model;            // camera model or replayed folder name
  std::string serial;           // serial number where known
  double pixel_pitch_um = 0.0;  // sensor pixel pitch where the device reports it, else 0
};

// Session-wide facts, written once at creation (SetHeader may replace them).
struct SessionHeader {
  std::string created;        // UTC creation time, ISO 8601 ("2024-05-01T12:00:00Z"); set by Create if empty
  SessionCamera camera;
  // Intrinsics of every shot, with their source ("user", "calibration",
  // "genicam", "exif", ...); nullopt: unknown, COLMAP will guess.
  std::optional<CameraIntrinsics> intrinsics;
  std::map<std::string, ControlValue> locked_controls;  // ControlName -> value held for the session
  nlohmann::json options = nlohmann::json::object();   // options the recording used, for the record
};

// What happened to a shot. The recorder writes kCaptured (or kRejected when
// it keeps rejected frames); reconstruction later sets the others. kRemoved:
// the person took the shot back out (Undo); its file stays, it is never fed
// to the SfM again. A session holding one is refused by a viewsphere older
// than kRemoved, naming the field, rather than silently reconstructed with it.
enum class ShotStatus { kCaptured, kRejected, kRegistered, kFailed, kRemoved };
const char* ShotStatusName(ShotStatus status);  // "captured", "rejected", "registered", "failed", "removed"
std::optional<ShotStatus> ParseShotStatus(const std::string& name);
// The reason recorded with kRemoved when the person removed the shot.
inline constexpr const char* kRemovedByPersonReason = "removed by the person";

// The quality gate's numbers for a shot (see capture/quality_gate.h).
struct ShotQuality {
  std::string verdict = "accept";   // QualityVerdictName()
  double sharpness = 0.0;           // variance of Laplacian at analysis width
  double relative_sharpness = 1.0;  // sharpness / median of recent frames
  double clipped_high = 0.0;        // fraction of pixels >= 250
  double clipped_low = 0.0;         // fraction of pixels <= 5
  double motion_px = 0.0;           // shift to the previous frame, pixels at analysis width
};

// One acknowledged shot as recorded in the manifest.
struct ShotRecord {
  int id = 0;                 // 1, 2, ... in capture order
  std::string file;           // relative to the session folder: "shots/0001.jpg"
  int64_t timestamp_ns = 0;   // capture timestamp from the source (device clock where known)
  std::string saved_at;       // UTC wall time the shot was saved, ISO 8601
  int width = 0;              // pixels
  int height = 0;             // pixels
  ShotQuality quality;
  ShotStatus status = ShotStatus::kCaptured;
  std::string reason;         // why it was rejected/failed; empty otherwise
  std::string source_name;    // replayed file name; empty for live cameras
  std::optional<double> subject_distance_m;  // camera-to-subject distance when known
  uint64_t bytes = 0;         // size of the JPEG file
  std::string checksum;       // FNV-1a 64 of the JPEG file, 16 hex digits
};

// A frame to be saved as a shot.
struct ShotInput {
  cv::Mat image;                      // CV_8UC3 BGR or CV_8UC1
  int64_t timestamp_ns = 0;           // capture timestamp from the source
  std::string source_name;            // replayed file name, if any
  std::optional<ExifInfo> source_exif;  // EXIF of the replayed file, if any
  std::optional<double> subject_distance_m;
  ShotQuality quality;
  ShotStatus status = ShotStatus::kCaptured;
  std::string reason;
};

// The write steps of the store, for fault injection in tests.
enum class SessionWriteStep {
  kShotWrite,         // writing shots/NNNN.jpg.tmp
  kShotFsync,         // fsync of the shot temp file
  kShotRename,        // rename to shots/NNNN.jpg
  kShotDirFsync,      // fsync of shots/
  kJournalWrite,      // appending the line to journal.jsonl
  kJournalFsync,      // fsync of journal.jsonl
  kManifestWrite,     // writing session.json.tmp
  kManifestFsync,     // fsync of session.json.tmp
  kManifestRename,    // rename to session.json
  kManifestDirFsync,  // fsync of the session folder
};
const char* SessionWriteStepName(SessionWriteStep step);
inline constexpr int kNumSessionWriteSteps = 10;

// Called before each write step with the file it touches; a non-zero return
// is an errno the step then fails with (a failed write still writes half its
// bytes, as a full disk would).
using SessionFaultHook = std::function<int(SessionWriteStep step, const std::string& path)>;

// How reading a session checks its shot files.
struct SessionVerifyOptions {
  // Every shot file is stat()ed, its JPEG markers walked to EOI
  // (capture/image_header.h) and its size and checksum compared with what was
  // saved: that finds any changed byte, and garbage in a shot's place, in one
  // read of the file. True: also decode each shot (reduced, greyscale), as
  // opening did before, at ~10x the cost (bench_session --open).
  bool decode_shots = false;
};

struct SessionStoreOptions {
  // JPEG quality for cv::imencode, 1..100.
  int jpeg_quality = 95;
  // session.json is rewritten once this many journal entries accumulated
  // since the last rewrite (and on Close).
  int checkpoint_every = 10;
  // Tests only: injects errors at write steps.
  SessionFaultHook fault_hook;
  // How Open() checks the acknowledged shots.
  SessionVerifyOptions verify;
  Status Check() const;
};

// A problem found while reading a session.
enum class SessionProblemKind {
  kNotASession,         // no folder or no session.json
  kBadManifest,         // session.json is not valid JSON, lacks fields or has wrong values
  kUnknownSchema,       // session.json from an unknown format or newer version
  kBadJournal,          // a complete (newline-terminated) journal line is damaged or has wrong values
  kJournalMismatch,     // journal and manifest disagree
  kMissingShot,         // an acknowledged shot file is missing
  kShotMismatch,        // a shot file's size or checksum differs from what was saved
  kUndecodableShot,     // a shot file does not decode as an image
  kTornJournalTail,     // unacknowledged unterminated last journal line (harmless)
  kLeftoverTemp,        // temp file of an interrupted write (harmless)
  kUnacknowledgedShot,  // shot file with no journal entry: the next id's interrupted save (harmless),
                        // or any other id (fatal: the journal lost entries; the file is kept)
};
const char* SessionProblemKindName(SessionProblemKind kind);  // "missing shot", ...

struct SessionProblem {
  SessionProblemKind kind;
  std::string file;     // the file concerned, relative to the session folder ("" for the folder)
  std::string message;  // plain words, naming the file and what to do
  bool fatal = true;    // false: harmless leftovers that opening for writing cleans up
};

// A session as read from disk, with what is wrong with it.
struct SessionSnapshot {
  std::string dir;
  int schema_version = 0;
  SessionHeader header;
  std::vector<ShotRecord> shots;  // acknowledged shots, by id
  uint64_t journal_seq = 0;       // last acknowledged journal entry
  uint64_t manifest_seq = 0;      // journal entry session.json was written after
  std::vector<SessionProblem> problems;
  // The first fatal problem as a Status (kNotFound, kCorrupt, kUnsupported), or OK.
  Status status() const;
};

// Reads and checks a session without changing anything (safe while a
// recorder writes it): manifest, journal replay, every shot file (exists,
// JPEG structure, size, checksum; decodes too when asked), leftovers.
SessionSnapshot VerifySession(const std::string& dir, const SessionVerifyOptions& options = {});

// "shots/0012.jpg" (at least 4 digits).
std::string ShotFileName(int id);

// The writer of one session. Holds DIR/.lock for its lifetime. Not thread-safe.
class SessionStore {
 public:
  // True when `dir` holds a session.json.
  static bool Exists(const std::string& dir);
  // Creates a new session in `dir` (created if missing; it must not hold a
  // session yet). kBusy when another process holds the lock;
  // kInvalidArgument, before anything is created, for a header that could
  // not be read back (text that is not UTF-8, invalid intrinsics, ...).
  static StatusOr<std::unique_ptr<SessionStore>> Create(const std::string& dir, SessionHeader header,
                                                        const SessionStoreOptions& options);
  // Opens an existing session to continue it: replays the journal, verifies
  // every acknowledged shot, removes temp files and unacknowledged shot files.
  // kCorrupt naming the problem when the session is damaged; kBusy when locked.
  static StatusOr<std::unique_ptr<SessionStore>> Open(const std::string& dir, const SessionStoreOptions& options);
  // Open() if `dir` holds a session, else Create(); `*created` says which.
  static StatusOr<std::unique_ptr<SessionStore>> OpenOrCreate(const std::string& dir, SessionHeader header,
                                                              const SessionStoreOptions& options,
                                                              bool* created = nullptr);

  ~SessionStore();
  SessionStore(const SessionStore&) = delete;
  SessionStore& operator=(const SessionStore&) = delete;

  // Encodes, tags and saves the next shot; OK means it is acknowledged (on
  // disk and in the journal). On failure nothing of it is acknowledged and
  // the session stays as it was; kNoSpace when the disk is full;
  // kInvalidArgument (nothing written) when its text is not UTF-8.
  Status AddShot(const ShotInput& input, ShotRecord* saved = nullptr);
  // Records a new status for shot `id` (journal entry, acknowledged on OK).
  Status UpdateShotStatus(int id, ShotStatus status, const std::string& reason);
  // Replaces the session-wide facts and rewrites session.json now;
  // kInvalidArgument (header unchanged) for one that could not be read back.
  Status SetHeader(const SessionHeader& header);
  // Rewrites session.json from the acknowledged state.
  Status Checkpoint();
  // Checkpoints and releases the lock. Further calls fail. Idempotent.
  Status Close();

  const std::string& dir() const { return dir_; }
  const SessionHeader& header() const { return header_; }
  const std::vector<ShotRecord>& shots() const { return shots_; }
  // Id the next AddShot will use.
  int next_shot_id() const { return next_id_; }
  // What Open() repaired (torn journal tail, temp files removed), for the log.
  const std::vector<std::string>& recovery_notes() const { return recovery_notes_; }

 private:
  SessionStore() = default;
  Status Lock();
  Status AppendJournal(const nlohmann::json& entry);
  Status WriteManifest();
  Status WriteFileAtomically(const std::string& dir_path, int dir_fd, const std::string& name,
                             const std::vector<uint8_t>& data, SessionWriteStep first_step);
  int Inject(SessionWriteStep step, const std::string& path) const;
  StatusOr<ExifInfo> ShotExif(const ShotInput& input, int width, int height) const;
  Status OpenFolders();
  Status OpenJournal(uint64_t valid_size);

  std::string dir_;
  SessionStoreOptions options_;
  SessionHeader header_;
  std::vector<ShotRecord> shots_;
  std::vector<std::string> recovery_notes_;
  int next_id_ = 1;
  uint64_t seq_ = 0;                 // last acknowledged journal entry
  uint64_t entries_since_manifest_ = 0;
  uint64_t journal_valid_size_ = 0;  // bytes of acknowledged journal lines
  uint64_t journal_file_size_ = 0;   // bytes in the file (more after a torn write)
  int lock_fd_ = -1;
  int dir_fd_ = -1;
  int shots_dir_fd_ = -1;
  int journal_fd_ = -1;
  bool closed_ = false;
};

// JSON forms, shared with tools that read session.json.
nlohmann::json ShotRecordToJson(const ShotRecord& shot);
nlohmann::json SessionHeaderToJson(const SessionHeader& header);
nlohmann::json CameraIntrinsicsToJson(const CameraIntrinsics& intrinsics);

}  // namespace viewsphere
