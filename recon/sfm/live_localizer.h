// Live pose localization before the shot: while the person aims, preview
// frames (640 px) are localized against the current sparse model of the SfM
// engine (SIFT of the frame matched with one descriptor per model point, PnP
// RANSAC) to show where the camera is, and to predict whether a shot taken
// now would register in the engine.
//
//   LiveLocalizer live(options);
//   SfM worker thread, after each registered shot:   live.Update(sfm);
//   preview thread, per frame:                       pose = live.Localize(frame);
//
// Update copies what localization needs out of the engine (points, their
// descriptors, shot poses, the camera, the engine's registration criteria)
// into an immutable index and swaps it in under a mutex; Localize takes a
// snapshot of the current index (a shared_ptr copy under the same mutex) and
// works without the lock, so a slow Update never stalls the preview and a
// Localize never sees a half-built index. Update must be called on the thread
// that drives the engine (IncrementalSfm is not thread-safe); Localize may
// run on any thread, concurrently with Update and with other Localize calls.
//
// Localize uses one thread of its own (OpenCV's SIFT may use more unless
// cv::setNumThreads(1) was called; the benchmark measures it on one core).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "capture/geometry.h"
#include "capture/status.h"
#include "recon/sfm/incremental_sfm.h"
#include "recon/sfm/features.h"
#include "recon/sfm/geometry.h"

namespace viewsphere {

enum class LiveMatcher {
  kAuto,        // brute force up to max_brute_force_points model points, FLANN above
  kBruteForce,  // the engine's exact matcher (MatchSiftFeatures) against every point
  kFlann,       // cv::flann randomized kd-trees (approximate) against every point
};

struct LiveLocalizerOptions {
  // Frames larger than this (longest side, pixels) are downscaled before
  // extraction; the camera intrinsics are scaled to the frame's size.
  int max_image_size = 640;
  // SIFT of a preview frame: fewer keypoints than a full shot (the engine's
  // 4000), since extraction and matching time grow with them. Extraction
  // runs on the frame halved to 320 px: OpenCV's SIFT doubles its input, so
  // the finest octave is at the frame's 640 px, without the upsampled octave
  // above it (which made SIFT 4x slower, ~250 ms CPU per frame, for the same
  // prediction; docs/live_pose.md). 0 = extract at the frame's size.
  SiftOptions sift{.max_image_size = 320, .max_num_features = 1000, .contrast_threshold = 0.02, .edge_threshold = 10.0};
  // Frame-to-point matching: the engine's ratio test and distance limit, and
  // mutual best matches (a model point matches one keypoint at most).
  SiftMatchOptions matching{.max_ratio = 0.8, .max_distance = 0.7, .cross_check = true};
  // How candidates are searched (see LiveMatcher).
  LiveMatcher matcher = LiveMatcher::kAuto;
  // kAuto: brute force up to this many model points, FLANN above (matching
  // 1000 keypoints with 6100 points, one core: ~40 ms brute force, ~30 ms
  // FLANN plus ~0.1 s to build its trees at Update).
  int max_brute_force_points = 6000;
  // FLANN: randomized kd-trees and leaves checked per query (more: closer to
  // exact, slower).
  int flann_trees = 4;
  int flann_checks = 64;
  // PnP RANSAC of the frame. The threshold is in frame pixels (640 px): the
  // engine's 8 px at full resolution is ~5 px here.
  AbsolutePoseOptions absolute_pose{.max_error_px = 6.0, .max_iterations = 1000, .confidence = 0.9999};
  // Localized (a pose is shown): at least this many PnP inliers ...
  int min_inliers_to_localize = 12;
  // ... that are at least this fraction of the matches.
  double min_inlier_ratio_to_localize = 0.15;
  // Prediction "a shot now would register": at least this many PnP inliers
  // and at least this fraction of the matches. Unset: the engine's own
  // criteria (IncrementalSfmOptions::min_inliers_to_register /
  // min_inlier_ratio), taken at Update. See docs/live_pose.md for how the
  // defaults were checked against real registrations.
  std::optional<int> min_inliers_to_predict;
  std::optional<double> min_inlier_ratio_to_predict;

  Status Check() const;
};

// Where the preview frame's camera is, and what a shot taken now would do.
struct LivePose {
  bool localized = false;  // a pose agreeing with enough model points was found
  Rigid3d cam_from_world;  // in the model's gauge; valid when localized
  int num_keypoints = 0;   // SIFT keypoints of the (downscaled) frame
  int num_candidates = 0;  // model points searched
  int num_matches = 0;     // frame keypoints matched to model points
  int num_inliers = 0;     // matches agreeing with the pose
  double inlier_ratio = 0.0;    // num_inliers / num_matches
  bool would_register = false;  // prediction: a shot now would register in the engine
  // Registered shot whose viewing direction is closest to the frame's, and
  // the angle between the two (valid when localized).
  std::string nearest_image_name;
  double angle_to_nearest_deg = 0.0;
  uint64_t index_version = 0;  // which Update the frame was localized against
  double seconds = 0.0;        // wall time of Localize
  // Plain words for the person, e.g. "too few model points in view — move
  // back toward the last shot (0007.jpg)".
  std::string message;
};

class LiveLocalizer {
 public:
  explicit LiveLocalizer(LiveLocalizerOptions options = LiveLocalizerOptions());
  ~LiveLocalizer();
  LiveLocalizer(const LiveLocalizer&) = delete;
  LiveLocalizer& operator=(const LiveLocalizer&) = delete;

  // Rebuilds the index from the engine's current model and swaps it in.
  // kFailedPrecondition when the engine has no model yet (the index is left
  // as it was). Call on the engine's thread.
  Status Update(const IncrementalSfm& sfm);
  // Drops the index (the model it was built from is gone, e.g. rebuilt without
  // a removed shot): Localize then fails as before the first Update. The next
  // Update's version is still higher than any before.
  void Clear();

  // Localizes one preview frame (8-bit gray or BGR, any size with the shots'
  // aspect ratio) against a snapshot of the current index. Errors:
  // kFailedPrecondition before the first successful Update, kInvalidArgument
  // for an empty frame, another pixel type or another aspect ratio. Not
  // being localized is an outcome (LivePose::localized), not an error.
  StatusOr<LivePose> Localize(const cv::Mat& frame) const;

  // Whether an index is loaded, and its version (0 = none; +1 per Update).
  bool HasIndex() const;
  uint64_t IndexVersion() const;
  // Points in the current index (0 when none).
  int NumIndexedPoints() const;
  // Seconds the last successful Update took (building the index included).
  double LastUpdateSeconds() const;

  const LiveLocalizerOptions& options() const { return options_; }

 private:
  struct Index;
  std::shared_ptr<const Index> Snapshot() const;

  const LiveLocalizerOptions options_;
  mutable std::mutex mutex_;  // guards index_ and last_update_s_
  std::shared_ptr<const Index> index_;
  uint64_t last_version_ = 0;  // of the newest index ever built (guarded by mutex_)
  double last_update_s_ = 0.0;
};

}  // namespace viewsphere
