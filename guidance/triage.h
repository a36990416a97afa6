// Failure triage of a shot that did not register (seed 002, section 3.1 and
// Figure 2), from its match statistics:
//   (a) far distance: few two-view inliers to any nearby shot, so the shot is
//       too far from the existing ones -> re-shoot closer, the failed hint's
//       step toward its anchor shortened by shorten_factor per failure;
//   (b) lack of geometry: it matched nearby shots but saw few existing 3D
//       points -> step back at the local farthest distance (see TriageFailure);
//   both -> (a), since where the person last shot is unknown.
#pragma once

#include <string>
#include <vector>

#include "capture/status.h"
#include "guidance/hints.h"
#include "guidance/object_frame.h"
#include "guidance/reconstruction_view.h"

namespace viewsphere {

struct TriageOptions {
  // Fewer two-view inlier matches to the best-matching nearby shot than this:
  // the shot was too far from the existing shots (case a).
  int min_inlier_matches = 30;
  // Enough inliers but fewer 2D-3D correspondences to existing points than
  // this: the existing geometry there is too poor (case b).
  int min_correspondences_2d3d = 30;
  // (a) each consecutive failure multiplies the hint's step by this...
  double shorten_factor = 0.5;
  // ... down to this fraction of the original step.
  double min_step_scale = 0.125;
  // (b) the target distance is the local farthest distance times this.
  double step_back_factor = 1.3;
  // (b) registered shots within this angle (seen from the centre) of the
  // failed target form the neighbourhood searched for the sparsest shot.
  double local_window_deg = 45.0;
  Status Check() const;
};

enum class FailureReason {
  kFarDistance,     // (a), also when both conditions hold
  kLackOfGeometry,  // (b)
  kUnknown,         // matched well yet failed (blur, motion): re-shoot in place
};
const char* FailureReasonName(FailureReason reason);  // "far-distance", "lack-of-geometry", "unknown"

// What the matcher and registrator reported for the failed shot.
struct MatchStatistics {
  int best_inlier_matches = 0;                       // two-view inliers to the best-matching registered shot
  image_id_t best_match_image_id = kInvalidImageId;  // that shot (kInvalidImageId when none matched)
  int correspondences_2d3d = 0;                      // its features matched to existing 3D points
};

struct TriageResult {
  FailureReason reason = FailureReason::kUnknown;
  std::string message;  // plain words: why it failed and what to do
  Hint hint;            // the re-shoot hint that replaces the next computed one
  // (b): the neighbourhood shot with the fewest points, whose place the person returns to.
  image_id_t sparsest_image_id = kInvalidImageId;
};

// Triage of a failed shot taken for `failed_hint`. `frame` is null before any
// reconstruction exists (then `shots` is empty). `current` indexes the person's
// current shot in `shots` (-1 without a frame); `consecutive_failures` counts
// this failure too (1 = first).
TriageResult TriageFailure(const ObjectFrame* frame, const ReconstructionView& view,
                           const std::vector<RegisteredShot>& shots, int current, const Hint& failed_hint,
                           const MatchStatistics& stats, int consecutive_failures, int travel_direction,
                           const HintOptions& hint_options, const TriageOptions& options);

}  // namespace viewsphere
