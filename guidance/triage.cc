#include "guidance/triage.h"

#include <algorithm>
#include <cstdio>
#include <unordered_map>

namespace viewsphere {

Status TriageOptions::Check() const {
  if (min_inlier_matches < 0 || min_correspondences_2d3d < 0)
    return Status(StatusCode::kInvalidArgument, "triage: match thresholds must be >= 0");
  if (!(shorten_factor > 0.0 && shorten_factor < 1.0))
    return Status(StatusCode::kInvalidArgument, "triage: shorten_factor must be in (0, 1)");
  if (!(min_step_scale > 0.0 && min_step_scale <= 1.0))
    return Status(StatusCode::kInvalidArgument, "triage: min_step_scale must be in (0, 1]");
  if (!(step_back_factor >= 1.0)) return Status(StatusCode::kInvalidArgument, "triage: step_back_factor must be >= 1");
  if (!(local_window_deg > 0.0 && local_window_deg <= 180.0))
    return Status(StatusCode::kInvalidArgument, "triage: local_window_deg must be in (0, 180]");
  return Status::Ok();
}

const char* FailureReasonName(FailureReason reason) {
  switch (reason) {
    case FailureReason::kFarDistance: return "far-distance";
    case FailureReason::kLackOfGeometry: return "lack-of-geometry";
    case FailureReason::kUnknown: return "unknown";
  }
  return "unknown";
}

TriageResult TriageFailure(const ObjectFrame* frame, const ReconstructionView& view,
                           const std::vector<RegisteredShot>& shots, int current, const Hint& failed_hint,
                           const MatchStatistics& stats, int consecutive_failures, int travel_direction,
                           const HintOptions& hint_options, const TriageOptions& options) {
  VS_CHECK(options.Check().ok());
  VS_CHECK(consecutive_failures >= 1);
  TriageResult result;
  const bool near = stats.best_inlier_matches >= options.min_inlier_matches;
  if (!near) {
    result.reason = FailureReason::kFarDistance;
  } else if (stats.correspondences_2d3d < options.min_correspondences_2d3d) {
    result.reason = FailureReason::kLackOfGeometry;
  } else {
    result.reason = FailureReason::kUnknown;
  }
  char text[320];
  const double new_scale = std::max(options.min_step_scale, failed_hint.step_scale * options.shorten_factor);

  // Before a reconstruction exists every answer is a shorter start step.
  const bool have_frame = frame != nullptr && !shots.empty() && current >= 0;
  if (!have_frame || (!failed_hint.has_target && result.reason != FailureReason::kLackOfGeometry)) {
    const double scale = result.reason == FailureReason::kUnknown ? failed_hint.step_scale : new_scale;
    result.hint = StartHint(1, travel_direction, scale, hint_options);
    std::snprintf(text, sizeof(text), "The shot did not register (%s, %d in a row). %s", FailureReasonName(result.reason),
                  consecutive_failures, result.hint.message.c_str());
    result.message = text;
    result.hint.message = result.message;
    return result;
  }

  const RegisteredShot& now = shots[static_cast<size_t>(current)];
  Hint hint;
  hint.from_image_id = now.image_id;
  hint.from = now.pose;

  if (result.reason == FailureReason::kFarDistance) {
    // Shorten the failed step toward its anchor (the shot it was measured from).
    hint = failed_hint;
    hint.from_image_id = now.image_id;
    hint.from = now.pose;
    if (hint.anchor_image_id == kInvalidImageId) {
      hint.anchor_image_id = failed_hint.from_image_id;
      hint.anchor = failed_hint.from;
    }
    const double t = new_scale / failed_hint.step_scale;
    const SphericalPose& a = hint.anchor;
    hint.target.azimuth_deg = WrapDegrees(a.azimuth_deg + t * WrapDegrees(failed_hint.target.azimuth_deg - a.azimuth_deg));
    hint.target.elevation_deg = a.elevation_deg + t * (failed_hint.target.elevation_deg - a.elevation_deg);
    hint.target.distance = a.distance + t * (failed_hint.target.distance - a.distance);
    hint.step_scale = new_scale;
    hint.kind = HintKind::kReshootCloser;
    FinishHint(*frame, hint_options, &hint);
    std::snprintf(text, sizeof(text), " (failure %d in a row: step shortened to %.0f%%)", consecutive_failures,
                  100.0 * new_scale);
    hint.message += text;
  } else if (result.reason == FailureReason::kLackOfGeometry) {
    // Local farthest distance: among the registered shots near the failed
    // target, the one that sees the fewest reconstructed points is where the
    // geometry is sparsest; the person returns there and steps back beyond the
    // farthest neighbour's distance so the new shot overlaps more shots and
    // sees more existing points.
    std::unordered_map<image_id_t, int> points_seen;
    for (const ScenePoint& p : view.points) {
      if (p.track.size() < 2) continue;
      for (image_id_t id : p.track) ++points_seen[id];
    }
    const Eigen::Vector3d aim = failed_hint.has_target ? PositionFromSpherical(failed_hint.target)
                                                       : PositionFromSpherical(now.pose);
    int sparsest = -1;
    int fewest = 0;
    double farthest = 0.0;
    double nearest_angle = 1e9;
    int nearest = current;
    for (size_t i = 0; i < shots.size(); ++i) {
      const double angle = AngleBetweenDeg(PositionFromSpherical(shots[i].pose), aim);
      if (angle < nearest_angle) {
        nearest_angle = angle;
        nearest = static_cast<int>(i);
      }
      if (angle > options.local_window_deg) continue;
      farthest = std::max(farthest, shots[i].pose.distance);
      const int seen = points_seen.count(shots[i].image_id) ? points_seen[shots[i].image_id] : 0;
      if (sparsest < 0 || seen < fewest) {
        sparsest = static_cast<int>(i);
        fewest = seen;
      }
    }
    if (sparsest < 0) {
      sparsest = nearest;
      farthest = shots[static_cast<size_t>(nearest)].pose.distance;
    }
    const RegisteredShot& at = shots[static_cast<size_t>(sparsest)];
    hint.kind = HintKind::kStepBack;
    hint.anchor_image_id = at.image_id;
    hint.anchor = at.pose;
    hint.target = at.pose;
    hint.target.distance = farthest * options.step_back_factor;
    hint.step_scale = failed_hint.step_scale;
    FinishHint(*frame, hint_options, &hint);
    result.sparsest_image_id = at.image_id;
  } else {
    hint = failed_hint;
    hint.from_image_id = now.image_id;
    hint.from = now.pose;
    FinishHint(*frame, hint_options, &hint);
    hint.message = "The last shot matched its neighbours but could not be placed (blurred or moving?): hold the camera "
                   "still and re-shoot at the same place: " +
                   DescribeMove(hint.from, hint.target, hint_options) + ".";
  }
  result.hint = hint;
  result.message = hint.message;
  return result;
}

}  // namespace viewsphere
