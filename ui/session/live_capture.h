// The live capture loop shared by `capture`, `replay`, `resume` and the
// window: a frame source recorded into a session (capture/session_recorder.h),
// every saved shot through the capture loop (synchronously for replays, on a
// ShotWorker for live cameras), the live pose of the preview against the model
// at 5 Hz, and auto-shoot at the hint. Front ends watch and steer it through
// LiveCaptureHooks; the terminal and the window differ only there.
#pragma once

#include <chrono>
#include <functional>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "capture/session_recorder.h"
#include "capture/source_registry.h"
#include "guidance/auto_shoot.h"
#include "guidance/capture_loop.h"
#include "recon/sfm/live_localizer.h"
#include "ui/session/session_loop.h"

namespace viewsphere {

// How a loop over a frame source runs.
struct LiveCaptureOptions {
  RecordOptions record;
  SessionLoopOptions session;
  // Replays: every shot is processed before the next frame is read (JSON lines
  // in order, latency per shot). Live cameras: SfM on a worker thread.
  bool synchronous = false;
  // Resume: re-run the SfM over the saved shots before new frames.
  bool catch_up = false;
  // Resumed replays skip the input files the session already holds.
  std::set<std::string> skip_sources;
  // Live cameras: shoot automatically when the live pose is at the hint and
  // predicts the shot would register (instead of the interval).
  bool auto_trigger = false;
  // ... within these tolerances of the hint's target.
  AutoShootOptions auto_shoot;
};

// What the preview shows between shots: the live pose against the hint.
struct LiveView {
  std::optional<LivePose> pose;
  std::chrono::steady_clock::time_point localized_at{}, printed_at{}, shot_at{};
  Hint hint;
  bool has_frame = false;
  ObjectFrame frame;
};

// "live: azimuth 35°, elevation 20°, 3.1 radii; move right 12° ...; a shot now would register"
std::string DescribeLive(const LiveView& view, const HintOptions& options);

struct LiveCaptureHooks {
  // Lines for the person (progress, notes) and problems that do not stop the loop.
  std::function<void(const std::string&)> info;
  std::function<void(const std::string&)> warning;
  // Checked between frames: true ends the loop cleanly (the session is saved).
  std::function<bool()> stop_requested;
  // With record.keys: the key pressed since the last call (must not block).
  std::function<RecordKey()> poll_key;
  // Every preview frame, on the recording thread, with the live view as it now is.
  std::function<void(const Frame& frame, const LiveView& live)> on_preview;
  // A shot was saved (before the SfM saw it).
  std::function<void(const ShotRecord& shot)> on_saved;
  // A live shot went through the loop (from the worker's completion, on the
  // recording thread): its record as the store now has it, the outcome and
  // the loop right after it. Replays (synchronous) report through SessionLoop's printing only.
  std::function<void(const ShotRecord& shot, const StatusOr<ShotOutcome>& outcome, const LoopSnapshot& after)>
      on_outcome;
  // Checked before each frame (must not block): a shot the person takes back out, by id, or
  // kUndoLastShot for the newest one not removed yet; nullopt for none. The loop waits for the shots
  // still in the SfM, then rebuilds the model without it on the recording thread (SessionLoop::RemoveShot):
  // no preview meanwhile, so a front end keeps drawing what it has.
  std::function<std::optional<int>()> poll_removal;
  // Its outcome, on the recording thread: the removal, or why it was refused (kNotFound,
  // kFailedPrecondition: nothing changed); every shot's record as the store now has it (the rebuild
  // may change other shots' statuses); the loop after it.
  std::function<void(const StatusOr<ShotRemoval>& removal, const std::vector<ShotRecord>& shots,
                     const LoopSnapshot& after)>
      on_removed;
};

struct LiveCaptureResult {
  RecordSummary summary;
  bool started = false;  // the session opened and the loop ran
};

LiveCaptureResult RunLiveCapture(const LiveCaptureOptions& options, const SourceRegistry& registry,
                                 const LiveCaptureHooks& hooks);

}  // namespace viewsphere
