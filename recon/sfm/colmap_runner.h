// COLMAP driven as a subprocess: one `colmap <command> <args...>` per call,
// started with fork + execve from an argv vector (never through a shell), in
// its own process group, with a timeout (SIGTERM to the group, then SIGKILL),
// its stdout and stderr captured to a log file and the last lines kept for
// messages, and the wall time measured.
//
// Stopping: while a call runs, SIGINT and SIGTERM delivered to this process
// (Ctrl-C, `kill`) stop colmap's process group the same way and the call
// returns kCancelled within a moment; the handler they replaced (e.g. a
// loop's StopSignals) still sees the signal, and a signal the process ignores
// stays ignored. CancelColmapRuns() does the same from code. colmap also dies
// with the thread that started it (PR_SET_PDEATHSIG = SIGKILL), so a
// viewsphere killed with SIGKILL or crashing leaves no colmap behind.
#pragma once

#include <chrono>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "capture/intrinsics.h"
#include "capture/status.h"

namespace viewsphere {

struct ColmapRunnerOptions {
  // The colmap executable: a path, or a name looked up on PATH. Empty = the
  // environment variable VIEWSPHERE_COLMAP if set, else "colmap".
  std::string binary;
  // A call running longer than this is stopped (SIGTERM, then SIGKILL after
  // `kill_grace`) and fails with kTimeout.
  std::chrono::milliseconds timeout{std::chrono::hours(2)};
  // Time between SIGTERM and SIGKILL.
  std::chrono::milliseconds kill_grace{std::chrono::seconds(2)};
  // Folder for one log file per call (created if missing); empty = no log files.
  std::string log_dir;
  // Output lines kept in memory for results and error messages: the last
  // `tail_lines`, and the first `head_lines` (what colmap says about its
  // set-up). Lines in neither are counted, not kept, so a call's memory does
  // not grow with its output.
  int tail_lines = 20;
  int head_lines = 20;
  // Longest line kept, bytes (a line without newlines, e.g. progress bars
  // redrawn with no '\r', is cut there and the rest counted).
  int max_line_bytes = 4096;
  // The log file stops growing at this size; a closing line says how many
  // bytes were not logged.
  uint64_t max_log_bytes = uint64_t{64} << 20;
  // Called with every output line as it arrives (progress); may be empty.
  std::function<void(const std::string& line)> on_line;
  // Polled while the call runs (every ~50 ms); true stops this call like
  // CancelColmapRuns() stops every call (kCancelled). May be empty.
  std::function<bool()> cancel_requested;
  // How messages name the program ("colmap mapper failed ..."); the runner
  // also runs viewsphere's own steps as children for the window.
  std::string program_name = "colmap";

  Status Check() const;
};

// What one finished call did.
struct ColmapRunResult {
  std::vector<std::string> argv;       // full command line, argv[0] = the resolved binary
  int exit_code = 0;                   // 0 for a result returned as OK
  double wall_s = 0.0;                 // wall time of the call
  std::string log_path;                // empty when ColmapRunnerOptions::log_dir is empty
  std::vector<std::string> head;       // first output lines (stdout and stderr interleaved)
  std::vector<std::string> tail;       // last output lines (a short output's lines are in both)
  uint64_t lines_dropped = 0;          // lines in neither head nor tail
  uint64_t bytes_dropped = 0;          // bytes cut from lines longer than max_line_bytes
  uint64_t log_bytes_dropped = 0;      // output bytes not written to the log (over max_log_bytes)
};

class ColmapRunner {
 public:
  explicit ColmapRunner(ColmapRunnerOptions options);

  // The executable that would run: the resolved path, or kUnavailable
  // ("colmap not found on PATH: ...").
  StatusOr<std::string> ResolveBinary() const;
  // Runs `colmap <args...>` (args[0] is the subcommand, e.g. "feature_extractor").
  // Outcomes: kUnavailable when colmap is missing; kTimeout naming the command;
  // kCancelled when stopped by SIGINT/SIGTERM or CancelColmapRuns() (or not
  // started, when that happened before); kInternal with the command and the
  // last output lines for a non-zero exit or a crash (the signal is named).
  StatusOr<ColmapRunResult> Run(const std::vector<std::string>& args) const;

  const ColmapRunnerOptions& options() const { return options_; }

 private:
  ColmapRunnerOptions options_;
};

// Arguments of `colmap feature_extractor` (CPU SIFT).
struct FeatureExtractionOptions {
  std::string database_path;   // created if missing
  std::string image_path;      // folder the image names are relative to
  std::string image_list_path; // optional: only the images listed (one name per line)
  // Known intrinsics: --ImageReader.camera_model and camera_params. Without,
  // COLMAP takes its focal prior from EXIF with `camera_model`.
  std::optional<CameraIntrinsics> camera;
  std::string camera_model = "SIMPLE_RADIAL";  // used when `camera` is unset
  bool single_camera = true;   // one camera for all images
  int existing_camera_id = -1; // > 0: add the images to this database camera
  int max_image_size = 0;      // > 0: downscale larger images for extraction
  int max_num_features = 0;    // > 0: cap per image
  int num_threads = -1;        // -1 = all cores

  Status Check() const;
};
std::vector<std::string> FeatureExtractorArgs(const FeatureExtractionOptions& options);

// Arguments of `colmap exhaustive_matcher` (CPU).
struct ExhaustiveMatchingOptions {
  std::string database_path;
  int num_threads = -1;  // -1 = all cores

  Status Check() const;
};
std::vector<std::string> ExhaustiveMatcherArgs(const ExhaustiveMatchingOptions& options);

// Arguments of `colmap matches_importer` for a list of image pairs (one
// "name1 name2" per line): matches exactly those pairs (CPU).
struct PairMatchingOptions {
  std::string database_path;
  std::string pairs_path;
  int num_threads = -1;  // -1 = all cores

  Status Check() const;
};
std::vector<std::string> MatchesImporterArgs(const PairMatchingOptions& options);

// Stops every colmap call in progress in this process and makes it return
// kCancelled (async-signal-safe: a signal handler may call it). Once asked,
// by this or by SIGINT/SIGTERM during a call, calls started afterwards return
// kCancelled at once (the user asked viewsphere to stop) until
// ClearColmapCancel().
void CancelColmapRuns();
void ClearColmapCancel();
bool ColmapCancelRequested();

// "colmap feature_extractor --database_path x ..." for messages (arguments
// with spaces quoted).
std::string CommandLineText(const std::vector<std::string>& argv);

}  // namespace viewsphere
