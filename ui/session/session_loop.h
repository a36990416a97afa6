// The capture loop bound to a session folder, shared by `capture`, `replay`,
// `resume` and `demo`: shots saved in the session go through the loop, their
// outcome is written back as the shot's status (registered / rejected /
// failed with the reason), printed as text or JSON lines, and the model is
// written to SESSION/model at the end.
//
//   SESSION/sfm/     the engine's workspace (database.db, colmap logs):
//                    derived from the shots, rebuilt by resume
//   SESSION/model/   COLMAP binary model + object.json
#pragma once

#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "capture/session_store.h"
#include "guidance/capture_loop.h"
#include "recon/sfm/known_poses.h"

namespace viewsphere {

struct SessionLoopOptions {
  CaptureLoopOptions loop;
  // One JSON object per shot and a summary line on stdout instead of text.
  bool json = false;
  // Print nothing (benchmarks).
  bool quiet = false;
  // Folder holding the replayed originals: the loop reads them there (no
  // JPEG re-encoding) and names the images as the input files. Empty: live.
  std::string originals_dir;
  // Shots with known cameras (replay --poses): the engine places them at their
  // poses (IncrementalSfmOptions::known_poses); Start copies them into
  // SESSION/poses/ with `poses_unit` unless the session has that copy already
  // (resume reads them from there).
  std::optional<KnownPoses> known_poses;
  // "m", "mm" or "" (unknown): what one unit of the known poses is.
  std::string poses_unit;
  // Seconds colmap may run (the final bundle adjustment) before it is stopped.
  double colmap_timeout_s = 600.0;
  // The runner counts whole milliseconds: a shorter timeout would be none.
  static constexpr double kMinColmapTimeoutS = 0.001;
  // Checks what the command line sets, naming each value by its flag.
  Status Check() const;
};

// {"shot": n, "file": ..., "status": ..., "reason": ..., "triage": ..., "hint": {...}, "latency_ms": ...}
nlohmann::json ShotOutcomeJson(const ShotOutcome& outcome);
// "kind": ..., "azimuth_deg", "elevation_deg", "distance" (object radii; null without a target), "message".
nlohmann::json HintJson(const Hint& hint);
// The next hint for a person at a terminal: target, direction in words.
std::string DescribeHint(const Hint& hint);
// Per-face coverage as a short line ("faces covered 14/18 reachable: ...").
std::string DescribeCoverage(const GuidanceReport& report, const HintOptions& options);

// SessionLoop::RemoveShot's id for an undo: the newest shot not removed yet.
inline constexpr int kUndoLastShot = 0;

// What taking a shot back out did.
struct ShotRemoval {
  int shot_id = 0;            // the shot removed
  int shots_reprocessed = 0;  // the session's shots not removed, fed to the new engine in their order
  int num_registered = 0;     // images in the model after it
  double seconds = 0.0;       // wall time of the rebuild
  std::string message;        // "shot 7 removed; model has 12 images"
};

class SessionLoop {
 public:
  SessionLoop(std::string session_dir, SessionLoopOptions options);

  // Creates the loop for the session's camera (known intrinsics stay fixed).
  // The engine workspace SESSION/sfm is derived data and is replaced.
  Status Start(const SessionHeader& header);
  bool started() const { return loop_ != nullptr; }

  // The loop's file and name for a saved shot (originals for replays).
  std::string PathOf(const ShotRecord& shot) const;
  std::string NameOf(const ShotRecord& shot) const;

  // Processes a saved shot synchronously, records its status in `store`
  // and prints the outcome. Unreadable shots are failed outcomes; engine
  // errors are returned.
  Status Process(SessionStore* store, const ShotRecord& shot);
  // Records an outcome computed elsewhere (ShotWorker) and prints it; `after`
  // is the loop as it was right after that shot (ShotWorker::Completion), so
  // this never reads the loop the worker may be changing.
  Status Record(SessionStore* store, const ShotRecord& shot, const StatusOr<ShotOutcome>& outcome,
                const LoopSnapshot& after);

  // Re-processes every acknowledged shot of `store` (resume), in order, except the removed ones.
  Status CatchUp(SessionStore* store);

  // Takes shot `id` (kUndoLastShot: the newest not removed yet) back out: records it in `store` as
  // kRemoved (kRemovedByPersonReason; its file stays), then replaces the loop by a new one fed the
  // session's other shots in their order, exactly as resume does (the engine cannot take a shot out of
  // a model that later shots were registered against; docs/gui.md "Removing a shot"). Not while a
  // ShotWorker runs the loop. kNotFound for an unknown shot or nothing left to undo, kFailedPrecondition
  // for one removed already (nothing changes then; ShotToRemove's refusals); any other error comes after
  // the removal is on disk (a resume then rebuilds without the shot) and leaves no usable loop.
  StatusOr<ShotRemoval> RemoveShot(SessionStore* store, int id);
  // The shot RemoveShot(store, id) would remove (kUndoLastShot resolved), or why it refuses.
  StatusOr<int> ShotToRemove(const SessionStore& store, int id) const;

  // Writes SESSION/model, records the shots a final retry registered in
  // `store` (may be null), prints the summary; the Status of the final
  // COLMAP adjustment or of a missing model.
  Status Finish(SessionStore* store);

  CaptureLoop* loop() { return loop_.get(); }
  const SessionLoopOptions& options() const { return options_; }
  int shots_processed() const { return shots_processed_; }
  // Outcomes so far: failed shots by triage class ("far-distance", ...),
  // rejected ones by finding ("facing-away", ...), and every latency.
  const std::map<std::string, int>& failed_by_triage() const { return failed_by_triage_; }
  const std::map<std::string, int>& rejected_by_finding() const { return rejected_by_finding_; }
  const std::vector<double>& latencies_ms() const { return latencies_ms_; }

 private:
  void Print(const std::string& line) const;
  // Feeds the session's shots that are not removed through the loop, in order; `what` starts the line.
  Status Reprocess(SessionStore* store, const std::string& what);
  // The loop's options for this session: workspace, colmap timeout, the
  // header's trusted intrinsics.
  CaptureLoopOptions LoopOptions(const SessionHeader& header) const;

  std::string session_dir_;
  SessionLoopOptions options_;
  std::unique_ptr<CaptureLoop> loop_;
  int shots_processed_ = 0;
  // Shots the loop could not read (failed outcomes it never saw): the
  // session numbers and counts them, the loop does not.
  int unreadable_ = 0;
  // The session's number of each shot by name, for the final retry's lines.
  std::map<std::string, int> shot_numbers_;
  std::map<std::string, int> failed_by_triage_;
  std::map<std::string, int> rejected_by_finding_;
  std::vector<double> latencies_ms_;
};

}  // namespace viewsphere
