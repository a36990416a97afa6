// The recording loop behind `viewsphere record`: opens a frame source with
// the full lifecycle, locks its controls, runs every frame through the
// quality gate and saves accepted shots into a session (capture/session_store.h).
#pragma once

#include <chrono>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "capture/intrinsics.h"
#include "capture/quality_gate.h"
#include "capture/session_store.h"
#include "capture/source_registry.h"
#include "capture/status.h"

namespace viewsphere {

struct RecordOptions {
  // Frame source URI, e.g. "aravis:Fake_1", "folder:/data/walk", "v4l2:/dev/video0".
  std::string camera_uri;
  // Session folder: created when missing, continued when it holds a session.
  std::string session_dir;
  // Shots to add in this run; 0 = until the stream ends or the user quits.
  int count = 0;
  // Seconds between shots; < 0 = default: every frame for replay sources,
  // 1 s for live cameras. Replays count their frames' timestamps, live
  // cameras the wall clock.
  double interval_s = -1.0;
  // "MODEL p1,p2,..." in COLMAP's order, e.g. "PINHOLE 520,520,320,240"; wins over everything else.
  std::string camera_params;
  // Calibration JSON written by `viewsphere calibrate`; used when camera_params is empty.
  std::string calibration_file;
  // Lens focal length in mm; with the pixel pitch the camera reports it gives intrinsics.
  double lens_focal_length_mm = 0.0;
  // Requested stream; 0 / empty = the camera's default.
  int width = 0;
  int height = 0;
  std::string pixel_format;  // PixelFormatName(), e.g. "BayerRG8"
  double frame_rate = 0.0;   // frames per second
  // Lock exposure, gain, focus and white balance for the whole session.
  bool lock_controls = true;
  // JPEG quality of the saved shots, 1..100.
  int jpeg_quality = 95;
  // Shoot when the user presses space or enter (q quits) instead of on the interval.
  bool keys = false;
  // A live camera that delivers no frame for this long ends the recording with kTimeout.
  double frame_timeout_s = 5.0;
  // session.json is rewritten every this many shots (the journal holds the rest).
  int checkpoint_every = 10;
  // Shot quality gate.
  QualityGateOptions quality;
  // Apply the gate's motion test; nullopt = automatic: on for live cameras
  // and videos, off for folder: replays, whose consecutive files are separate
  // photos (their shift is the baseline between views, not motion blur).
  std::optional<bool> check_motion;

  // Options of the command that records (replay, capture), kept in the
  // manifest under "app" so `viewsphere resume` can continue the same way.
  nlohmann::json app_options = nlohmann::json::object();

  Status Check() const;
  // The options as recorded in the session manifest.
  nlohmann::json ToJson() const;
};

// What the user asked for through the keyboard (--keys).
enum class RecordKey { kNone, kShoot, kQuit };

// Hooks into the caller (the CLI): output and user input.
struct RecordEvents {
  // One line of progress for the user (stdout): saved shots, notes.
  std::function<void(const std::string&)> info;
  // One line about a problem that does not stop the recording (stderr).
  std::function<void(const std::string&)> warning;
  // Checked between frames: true ends the recording cleanly (SIGINT/SIGTERM).
  std::function<bool()> stop_requested;
  // With RecordOptions::keys: the key pressed since the last call, if any (must not block).
  std::function<RecordKey()> poll_key;
  // Every frame the source delivers, before the quality gate (preview, live pose).
  std::function<void(const Frame& frame)> on_frame;
  // When set (and keys is off), decides whether a frame is to be a shot,
  // replacing the interval (e.g. "the live pose is at the hint"; a resumed
  // replay skips the files it already saved).
  std::function<bool(const Frame& frame)> shot_due;
  // On the recording thread, once the session is open: before each frame
  // (saved == nullptr), after each saved shot, and with `final` before the
  // session closes. The caller may change shot statuses through `store` here
  // (the store is single-threaded). A non-OK Status ends the recording with it.
  std::function<Status(SessionStore* store, const ShotRecord* saved, bool final)> on_store;
};

// Unreadable replayed files whose messages RecordSummary keeps and prints.
inline constexpr int kMaxBadInputMessages = 100;

struct RecordSummary {
  std::string session_dir;
  bool resumed = false;       // the session existed before this run
  bool interrupted = false;   // ended by stop_requested or the q key
  int shots_saved = 0;        // in this run
  int session_shots = 0;      // in the session after this run
  int frames_seen = 0;        // frames delivered by the source
  int frames_rejected = 0;    // frames the quality gate refused while a shot was due
  std::map<std::string, int> rejected_by_verdict;  // QualityVerdictName -> count
  // Messages of the first kMaxBadInputMessages unreadable replayed files (a
  // looping replay meets the same ones on every round, so the list is capped)
  // and how many there were in all, listed or not.
  std::vector<std::string> bad_inputs;
  int bad_input_count = 0;
  std::optional<CameraIntrinsics> intrinsics;      // used for the shots, if any
  std::string last_shot_file;                      // "shots/0012.jpg"
  // Why the recording failed (device lost, disk full, unreadable inputs), or OK.
  Status status;
};

// Records shots from `options.camera_uri` into `options.session_dir`.
// Never loses a saved shot: on any failure the session on disk stays valid.
RecordSummary RecordShots(const RecordOptions& options, const SourceRegistry& registry, const RecordEvents& events);

// Intrinsics for `width` x `height` frames by precedence: camera_params >
// calibration file > pixel pitch with lens focal length > `frame_exif` > none.
// `*note` says where they came from or why there are none.
StatusOr<std::optional<CameraIntrinsics>> ResolveIntrinsics(const RecordOptions& options, const SourceInfo& info,
                                                            const std::optional<ExifInfo>& frame_exif, int width,
                                                            int height, std::string* note);

}  // namespace viewsphere
