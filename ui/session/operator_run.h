// The simulated operator on real SfM: the synthetic world is rendered where a
// virtual person stands, who follows the hints (or walks a fixed ring, the
// baseline), and every shot goes through the real capture loop and session
// store. Drives `viewsphere demo`, its resume, and `viewsphere bench operator`.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>

#include "capture/status.h"
#include "fixtures/renderer.h"
#include "fixtures/simulated_operator.h"
#include "fixtures/synthetic_world.h"
#include "recon/sfm/live_localizer.h"
#include "ui/session/session_loop.h"

namespace viewsphere {

struct OperatorRunOptions {
  SyntheticSceneOptions scene;
  // Camera of every shot: PINHOLE, principal point at the centre (kept fixed in SfM).
  int width = 640;
  int height = 480;
  double focal_px = 560.0;
  RenderOptions render{.msaa_samples = 2};
  OperatorOptions person;
  // The first shot: elevation and distance from the object centre (object bounding radii).
  double start_elevation_deg = 20.0;
  double start_distance = 2.6;
  // Shot budget.
  int max_shots = 60;
  // false: the ring baseline (ring_step_deg around at the start elevation, hints ignored).
  bool guided = true;
  double ring_step_deg = 10.0;
  // Guided: before each shot the person checks the live pose of the preview
  // (recon/sfm/live_localizer.h); when it predicts the shot would not register,
  // they move halfway back toward the hint's anchor shot, at most this many
  // times. 0 = shoot without looking.
  int live_pose_retries = 2;
  Status Check() const;
};

struct OperatorRunResult {
  int shots = 0;
  int registered = 0;
  bool complete = false;
  int shots_to_complete = 0;  // shots taken when the verdict turned complete (0 when never)
  std::map<std::string, int> failed;    // by triage class
  std::map<std::string, int> rejected;  // by examination finding
  std::vector<double> latencies_ms;
  // The live pose's prediction for the shot actually taken vs what SfM did
  // (shots with a model to localize against).
  int predicted_and_registered = 0, predicted_not_registered = 0;
  int unpredicted_registered = 0, unpredicted_not_registered = 0;
  int live_pose_moves = 0;              // times the person moved because of a "would not register"
  std::vector<double> live_pose_ms;     // per preview localization
};

// What the person sees and what the loop says at a moment of the walk, for a
// front end watching it (the window). Valid during the call only.
struct OperatorView {
  enum class Moment {
    kBeforeMove,  // standing where the last shot was taken (or the start), the next hint known
    kAfterShot,   // the shot went through the loop; its status is in the store
  };
  Moment moment = Moment::kBeforeMove;
  const cv::Mat* image = nullptr;   // the camera's view there (BGR)
  std::optional<LivePose> live;     // that view's live pose, once a model exists
  const CaptureLoop* loop = nullptr;
  const SessionStore* store = nullptr;
  const ShotRecord* shot = nullptr;  // kAfterShot: the shot, as the store now has it
};
// Called on the run's thread; set `*stop` to end the walk early (the session
// is then finished and saved as at the end of the budget). A non-OK Status ends
// the run with it.
using OperatorObserver = std::function<Status(const OperatorView& view, bool* stop)>;

// Runs (or, with `resume`, continues) a simulated capture into `session_dir`.
// `session` options control the loop and its output; `observer` watches it.
StatusOr<OperatorRunResult> RunSimulatedOperator(const std::string& session_dir, const OperatorRunOptions& options,
                                                 const SessionLoopOptions& session, bool resume,
                                                 const OperatorObserver& observer = {});

}  // namespace viewsphere
