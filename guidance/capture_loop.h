// The guided capture loop's controller: every shot becomes an incremental SfM
// update (recon/sfm/incremental_sfm.h) and a new hint (guidance/guidance.h).
//
//   CaptureLoop loop(options);
//   loop.Begin();
//   show loop.hint();
//   per shot saved by the caller:
//     outcome = loop.ProcessShot(path, name);  // match the guidance's pairs, register,
//                                              // triangulate, adjust, examine or triage
//     show outcome.next_hint (and outcome.reason when rejected or failed)
//   loop.Finish(SESSION/model);                // global adjustment, model + object.json
//
// The loop is single-threaded and does no capture I/O; ShotWorker
// (guidance/shot_worker.h) runs it beside the preview.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "capture/status.h"
#include "guidance/guidance.h"
#include "recon/sfm/incremental_sfm.h"
#include "recon/sfm/object_volume.h"

namespace viewsphere {

struct CaptureLoopOptions {
  GuidanceOptions guidance;
  // The engine; sfm.workspace_dir is where its database lives (SESSION/sfm).
  IncrementalSfmOptions sfm;
  // At most this many match partners per shot: the previous shots the pair
  // selection always keeps, then the registered shots nearest the expected
  // azimuth. Bounds the per-shot matching cost as the session grows.
  int max_match_partners = 8;
  // false for replays: the shots were not taken for our hints, so a new shot's
  // expected azimuth is unknown and it is matched with the previous shots and
  // the registered ones (most recent first, within the cap).
  bool hints_followed = true;
  // Replays: partners of a shot before its pose is known (the previous
  // shots, then the shots image retrieval ranks highest, then the most
  // recently registered); the rematch brings the rest. A replayed folder's
  // order is not trusted: it may be shuffled or have gaps.
  int max_unknown_pose_partners = 4;
  // A shot that neither registers nor starts the model with its chosen
  // partners is matched with up to this many more shots ranked by image
  // retrieval (registered ones once a model exists) and tried again; Finish's
  // retry puts them first too (0 = off).
  int max_retrieved_partners = 4;
  // Replays: after every registration the shots that failed or wait are
  // tried again against the grown model (their pairs are matched already,
  // so this costs PnP only); they register as also_registered of that shot.
  bool retry_failed_after_registration = false;
  // A shot registered by PnP is matched again (guided by the two poses) with
  // up to this many registered shots within the pair selection's azimuth
  // window of its now known pose, nearest first, and triangulated with them
  // (0 = off). Before the object frame exists, the angle at the centroid of
  // the points the shot sees stands in for the azimuth difference.
  int max_rematch_partners = 4;
  // Finish(): shots that failed are tried again against the final model,
  // matched with the registered shots nearest in capture order that they
  // were not matched with yet (replays; a live person re-shoots instead).
  bool retry_failed_at_finish = false;
  // Finish(): COLMAP's bundle_adjuster over the whole model after the
  // in-process global adjustment (the reference; seconds).
  bool final_colmap_adjust = true;
  // Object volume written by Finish(): points within this many object radii of
  // the centre enter the box...
  double volume_gate_radii = 2.5;
  // ... which spans these quantiles of their coordinates on each axis ...
  double volume_quantile = 0.02;
  // ... grown by this fraction of its size on every side.
  double volume_padding = 0.1;
  // With silhouette coverage (a textureless object) the points are the table
  // around the object, not the object: the box's sides and top are then this
  // many object radii from the centre, and only its floor comes from the points.
  double silhouette_volume_radii = 1.25;
  Status Check() const;
};

enum class ShotState {
  kRegistered,  // in the model and accepted
  kRejected,    // registered but examined as a wrong position, removed again
  kFailed,      // did not register (triage says why)
  kWaiting,     // the first shot: waits for a partner with enough baseline
};
const char* ShotStateName(ShotState state);  // "registered", "rejected", "failed", "waiting"

// What happened to one shot.
struct ShotOutcome {
  int shot = 0;  // 1, 2, ... in the order given to the loop
  image_id_t image_id = kInvalidImageId;
  std::string name;  // model image name
  std::string file;  // the file processed
  ShotState state = ShotState::kFailed;
  // Plain words: why it was rejected or failed, or what it waits for; empty when registered.
  std::string reason;
  std::optional<FailureReason> triage;  // failed shots: far distance / lack of geometry / unknown
  // Earlier shots that registered through this one (the initial pair's partner).
  std::vector<std::string> also_registered;
  ExaminationResult examination;  // registered shots: the findings (some do not reject in replays)
  Hint hint;       // the hint the shot was taken for
  Hint next_hint;  // what to do now
  std::vector<std::string> partners;  // shots it was matched with
  ShotMatchStatistics stats;
  double latency_ms = 0.0;  // from ProcessShot's start to the new hint
  int num_registered = 0;   // model size after this shot
  bool complete = false;    // the completeness verdict after this shot
  // The object frame after this shot (for showing a live pose against next_hint).
  bool has_frame = false;
  ObjectFrame frame;
};

// What the loop says after a shot, copied on the thread that runs the loop so
// that another thread can show it: CaptureLoop is not thread-safe, and while
// a ShotWorker processes the next shot the loop's report is changing.
// The model as a screen draws it: a regular stride of its points (at most
// LoopSnapshot::kMaxPreviewPoints) and every registered image's pose.
struct ModelPreview {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3f> colors;        // RGB in [0, 1]
  std::vector<Rigid3d> cam_from_world;        // registered images
};

struct LoopSnapshot {
  static constexpr size_t kMaxPreviewPoints = 20000;
  GuidanceReport report;  // frame, faces, verdict, hint
  int num_registered = 0;
  bool complete = false;  // CaptureLoop::Complete()
  bool finished = false;  // CaptureLoop::Finished()
  CameraIntrinsics camera;  // the engine's intrinsics now, once it has a model (the screen projects with them)
  // The model's points and cameras now (null before there is a model).
  std::shared_ptr<const ModelPreview> model;
};

class CaptureLoop {
 public:
  explicit CaptureLoop(CaptureLoopOptions options);

  // Starts the engine (creates sfm.workspace_dir and its database) and the first hint.
  Status Begin();

  // One shot, start to end. Errors are Status (an unreadable file, a second
  // image size, the engine failing); a shot that does not register is an outcome.
  StatusOr<ShotOutcome> ProcessShot(const std::string& image_path, const std::string& image_name = "");

  // Global adjustment, then the model (COLMAP binary) and object.json into
  // `model_dir`. With final_colmap_adjust, COLMAP's bundle_adjuster refines it
  // and the model is rewritten; if colmap fails the in-process model stays
  // written and the Status says so.
  Status Finish(const std::string& model_dir);
  // Outcomes of the shots that registered in Finish()'s retry.
  const std::vector<ShotOutcome>& retried() const { return retried_; }

  // The analysis after the last shot: frame, faces, coverage, verdict, hint.
  const GuidanceReport& report() const { return report_; }
  const Hint& hint() const { return report_.hint; }
  bool Complete() const { return report_.has_frame && report_.verdict.complete; }
  bool Finished() const { return report_.hint.kind == HintKind::kComplete; }
  int NumRegistered() const { return sfm_.NumRegistered(); }
  // A copy of the above, for another thread.
  LoopSnapshot Snapshot() const;
  int NumShots() const { return static_cast<int>(shots_.size()); }
  const IncrementalSfm& sfm() const { return sfm_; }
  const GuidanceState& guidance_state() const { return state_; }
  // The state of every shot given so far, by name.
  ShotState StateOf(const std::string& name) const;

  // The engine's model as guidance sees it (cameras in capture order).
  ReconstructionView View() const;
  // The object volume from the current frame (kFailedPrecondition without one).
  StatusOr<ObjectVolume> Volume() const;

 private:
  struct Shot {
    image_id_t image_id = kInvalidImageId;
    std::string name;
    ShotState state = ShotState::kWaiting;
  };
  std::vector<std::string> ChoosePartners(image_id_t image_id, const Hint& hint) const;
  // Triangulation and local (and when due, global) adjustment after a registration.
  Status UpdateModel();
  void Examine(ShotOutcome* outcome);
  // The second round of matches of a shot registered by PnP (see max_rematch_partners).
  Status Rematch(const std::string& name);
  Status RetryFailed();
  // RegisterNext of a failed or waiting shot; when it registers, its second
  // round of matches, the model update and its new state follow.
  StatusOr<RegisterResult> RegisterAgain(Shot* shot);
  // retry_failed_after_registration: registers the failed and waiting shots
  // that now can; their names go to `registered`.
  Status RetryUnregistered(std::vector<std::string>* registered);

  CaptureLoopOptions options_;
  IncrementalSfm sfm_;
  GuidanceState state_;
  GuidanceReport report_;
  std::vector<Shot> shots_;  // capture order
  std::map<image_id_t, size_t> shot_index_;
  std::vector<ShotOutcome> retried_;
};

// Plain data of a reconstruction for guidance: every shot of `capture_order`
// (registered ones with their pose), the model's points with tracks,
// triangulation angles and errors.
ReconstructionView MakeReconstructionView(const SparseModel& model, const std::vector<image_id_t>& capture_order);

}  // namespace viewsphere
