#include "guidance/hints.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "capture/stats.h"

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Forward azimuth change in [0, 360) when walking in `direction`.
double ForwardDelta(double from_deg, double to_deg, int direction) {
  double delta = std::fmod(direction * (to_deg - from_deg), 360.0);
  if (delta < 0.0) delta += 360.0;
  return delta;
}

// Rotates unit vector `from` toward unit vector `to` by `angle_deg` (slerp).
Eigen::Vector3d RotateToward(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double angle_deg) {
  Eigen::Vector3d axis = from.cross(to);
  if (axis.norm() < 1e-12) return from;
  axis.normalize();
  return Eigen::AngleAxisd(angle_deg * kDeg, axis) * from;
}

std::string JoinFaceNames(const std::vector<int>& faces, const Icosahedron& icosahedron) {
  std::string text;
  for (size_t i = 0; i < faces.size(); ++i) {
    if (i > 0) text += i + 1 == faces.size() ? " and " : ", ";
    text += icosahedron.FaceName(faces[i]);
  }
  return text;
}

std::string FormatDeg(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.0f°", std::abs(value));
  return text;
}

}  // namespace

Status HintOptions::Check() const {
  if (!(azimuth_step_deg > 0.0 && azimuth_step_deg < 90.0))
    return Status(StatusCode::kInvalidArgument, "hints: azimuth_step_deg must be in (0, 90)");
  if (!(ring_max_gap_deg >= azimuth_step_deg && ring_max_gap_deg < 180.0))
    return Status(StatusCode::kInvalidArgument, "hints: ring_max_gap_deg must be in [azimuth_step_deg, 180)");
  if (!(ring_max_elevation_deg > -90.0 && ring_max_elevation_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "hints: ring_max_elevation_deg must be in (-90, 90]");
  if (!(max_step_deg > 0.0 && max_step_deg < 90.0))
    return Status(StatusCode::kInvalidArgument, "hints: max_step_deg must be in (0, 90)");
  if (!(certain_threshold > 0.0 && certain_threshold <= 1.0))
    return Status(StatusCode::kInvalidArgument, "hints: certain_threshold must be in (0, 1]");
  if (!(travel_weight >= 0.0)) return Status(StatusCode::kInvalidArgument, "hints: travel_weight must be >= 0");
  if (max_attempts_per_face < 1) return Status(StatusCode::kInvalidArgument, "hints: max_attempts_per_face must be >= 1");
  if (!(min_elevation_deg >= -90.0 && min_elevation_deg < max_elevation_deg && max_elevation_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "hints: need -90 <= min_elevation_deg < max_elevation_deg <= 90");
  if (!(words_azimuth_deg >= 0.0 && words_elevation_deg >= 0.0 && words_distance_ratio >= 0.0))
    return Status(StatusCode::kInvalidArgument, "hints: words_* thresholds must be >= 0");
  return Status::Ok();
}

const char* HintKindName(HintKind kind) {
  switch (kind) {
    case HintKind::kStart: return "start";
    case HintKind::kHorizontal: return "horizontal";
    case HintKind::kReplenish: return "replenish";
    case HintKind::kReshootCloser: return "reshoot-closer";
    case HintKind::kStepBack: return "step-back";
    case HintKind::kComplete: return "complete";
  }
  return "unknown";
}

RingCoverage ComputeRingCoverage(const std::vector<RegisteredShot>& shots, int current, int travel_direction,
                                 const HintOptions& options) {
  VS_CHECK(travel_direction == 1 || travel_direction == -1);
  RingCoverage ring;
  std::vector<int> ring_shots;
  std::vector<double> distances, elevations, azimuths;
  for (size_t i = 0; i < shots.size(); ++i) {
    distances.push_back(shots[i].pose.distance);
    if (shots[i].pose.elevation_deg > options.ring_max_elevation_deg) continue;
    ring_shots.push_back(static_cast<int>(i));
    elevations.push_back(shots[i].pose.elevation_deg);
    azimuths.push_back(WrapDegrees(shots[i].pose.azimuth_deg));
  }
  ring.num_ring_shots = static_cast<int>(ring_shots.size());
  // 0 (not NaN) without shots / without ring shots, as RingCoverage starts.
  ring.median_distance = distances.empty() ? 0.0 : Median(std::move(distances));
  ring.median_elevation_deg = elevations.empty() ? 0.0 : Median(std::move(elevations));
  if (ring_shots.empty()) return ring;

  std::sort(azimuths.begin(), azimuths.end());
  ring.max_gap_deg = azimuths.front() + 360.0 - azimuths.back();
  for (size_t i = 1; i < azimuths.size(); ++i) ring.max_gap_deg = std::max(ring.max_gap_deg, azimuths[i] - azimuths[i - 1]);
  ring.complete = ring_shots.size() >= 2 && ring.max_gap_deg <= options.ring_max_gap_deg;

  // Start from the current shot (or the ring shot nearest it in azimuth) and
  // hop forward over gaps no wider than the limit, as far as possible each hop.
  int start = ring_shots.front();
  if (current >= 0 && current < static_cast<int>(shots.size())) {
    double best = 1e9;
    for (int i : ring_shots) {
      const double d = std::abs(WrapDegrees(shots[static_cast<size_t>(i)].pose.azimuth_deg -
                                            shots[static_cast<size_t>(current)].pose.azimuth_deg));
      if (i == current) {
        start = i;
        break;
      }
      if (d < best) {
        best = d;
        start = i;
      }
    }
  }
  ring.frontier = start;
  double travelled = 0.0;
  for (size_t hop = 0; hop <= ring_shots.size() && travelled < 360.0; ++hop) {
    const double position = shots[static_cast<size_t>(ring.frontier)].pose.azimuth_deg;
    int next = -1;
    double best_delta = 0.0;
    for (int i : ring_shots) {
      const double delta = ForwardDelta(position, shots[static_cast<size_t>(i)].pose.azimuth_deg, travel_direction);
      if (delta > 1e-9 && delta <= options.ring_max_gap_deg && delta > best_delta) {
        best_delta = delta;
        next = i;
      }
    }
    if (next < 0) break;
    ring.frontier = next;
    travelled += best_delta;
  }
  return ring;
}

CompletenessVerdict JudgeCompleteness(const std::vector<FaceCertainty>& faces, const std::vector<int>& face_attempts,
                                      const Icosahedron& icosahedron, const HintOptions& options) {
  VS_CHECK(faces.size() == static_cast<size_t>(Icosahedron::kNumFaces));
  CompletenessVerdict verdict;
  int reachable = 0;
  for (const FaceCertainty& face : faces) {
    if (!face.reachable) {
      verdict.unreachable_faces.push_back(face.face);
      continue;
    }
    ++reachable;
    if (face.certainty >= options.certain_threshold) {
      if (CoveredBySilhouettesOnly(face, options.certain_threshold)) verdict.silhouette_only_faces.push_back(face.face);
      continue;
    }
    const int attempts = face.face < static_cast<int>(face_attempts.size()) ? face_attempts[static_cast<size_t>(face.face)] : 0;
    (attempts >= options.max_attempts_per_face ? verdict.given_up_faces : verdict.missing_faces).push_back(face.face);
  }
  verdict.complete = verdict.missing_faces.empty() && verdict.given_up_faces.empty();
  verdict.finished = verdict.missing_faces.empty();
  char head[160];
  if (verdict.complete) {
    std::snprintf(head, sizeof(head), "Complete: all %d reachable faces are covered (certainty >= %.2f).", reachable,
                  options.certain_threshold);
  } else if (verdict.finished) {
    std::snprintf(head, sizeof(head), "Finished with gaps: %zu face(s) stayed below certainty %.2f after %d shots each: ",
                  verdict.given_up_faces.size(), options.certain_threshold, options.max_attempts_per_face);
  } else {
    std::snprintf(head, sizeof(head), "Not complete: %zu reachable face(s) are below certainty %.2f: ",
                  verdict.missing_faces.size(), options.certain_threshold);
  }
  verdict.message = head;
  if (!verdict.complete) {
    verdict.message += JoinFaceNames(verdict.finished ? verdict.given_up_faces : verdict.missing_faces, icosahedron);
    verdict.message += verdict.finished ? " (too few features there: add light or texture nearby, or accept the gap)."
                                        : ".";
  }
  if (!verdict.silhouette_only_faces.empty()) {
    char line[200];
    std::snprintf(line, sizeof(line),
                  " %zu covered face(s) are seen by the shots but SfM found too few points there (no texture?): ",
                  verdict.silhouette_only_faces.size());
    verdict.message += line;
    verdict.message += JoinFaceNames(verdict.silhouette_only_faces, icosahedron);
    verdict.message +=
        ". Their shape comes from the silhouettes: `viewsphere segment DIR`, then `viewsphere hull DIR --photo`.";
  }
  if (!verdict.unreachable_faces.empty()) {
    bool all_bottom = true;
    for (int f : verdict.unreachable_faces) all_bottom = all_bottom && icosahedron.face(f).band == FaceBand::kBottom;
    char tail[200];
    if (all_bottom && verdict.unreachable_faces.size() == 5) {
      std::snprintf(tail, sizeof(tail),
                    " The 5 bottom faces cannot be seen with the object on a table: turn it over and capture a second "
                    "session to cover them.");
    } else {
      std::snprintf(tail, sizeof(tail),
                    " %zu face(s) point into the support plane and cannot be seen: turn the object over and capture a "
                    "second session to cover them.",
                    verdict.unreachable_faces.size());
    }
    verdict.message += tail;
  }
  return verdict;
}

std::string DescribeMove(const SphericalPose& from, const SphericalPose& to, const HintOptions& options) {
  std::vector<std::string> parts;
  const double azimuth = WrapDegrees(to.azimuth_deg - from.azimuth_deg);
  // Azimuth means nothing when either end is straight above or below the object.
  const bool near_pole = std::abs(from.elevation_deg) > 85.0 || std::abs(to.elevation_deg) > 85.0;
  if (!near_pole && std::abs(azimuth) >= options.words_azimuth_deg)
    parts.push_back(std::string("move ") + (azimuth > 0 ? "right " : "left ") + FormatDeg(azimuth) + " around the object");
  const double elevation = to.elevation_deg - from.elevation_deg;
  if (std::abs(elevation) >= options.words_elevation_deg)
    parts.push_back(std::string(elevation > 0 ? "raise" : "lower") + " the camera " + FormatDeg(elevation));
  if (from.distance > 0.0) {
    const double ratio = to.distance / from.distance;
    if (ratio > 1.0 + options.words_distance_ratio) parts.push_back("step back");
    if (ratio < 1.0 - options.words_distance_ratio) parts.push_back("step closer");
  }
  if (parts.empty()) return "stay where you are and shoot again, aiming at the object";
  std::string text;
  for (size_t i = 0; i < parts.size(); ++i) text += (i == 0 ? "" : ", ") + parts[i];
  return text + ", aiming at the object";
}

void FinishHint(const ObjectFrame& frame, const HintOptions& options, Hint* hint) {
  hint->has_target = true;
  const Eigen::Vector3d target = PositionFromSpherical(hint->target);
  hint->target_distance_sfm = hint->target.distance * frame.radius;
  hint->target_center_sfm = frame.ToSfm(target);
  hint->look_at_sfm = frame.center;
  hint->arrow = target - PositionFromSpherical(hint->from);
  hint->azimuth_step_deg = WrapDegrees(hint->target.azimuth_deg - hint->from.azimuth_deg);
  std::string prefix;
  switch (hint->kind) {
    case HintKind::kHorizontal: prefix = "Next shot around the object: "; break;
    case HintKind::kReplenish: prefix = "Fill in the view from the least covered side: "; break;
    case HintKind::kReshootCloser:
      prefix = "The last shot did not register: it was too far from the existing shots. Re-shoot closer to them: ";
      break;
    case HintKind::kStepBack:
      prefix = "The last shot did not register: too few reconstructed points around it. Step back to see more of "
               "the object: ";
      break;
    case HintKind::kStart:
    case HintKind::kComplete: break;
  }
  hint->message = prefix + DescribeMove(hint->from, hint->target, options) + ".";
}

Hint StartHint(int shots_taken, int travel_direction, double step_scale, const HintOptions& options) {
  Hint hint;
  hint.kind = HintKind::kStart;
  hint.step_scale = step_scale;
  if (shots_taken == 0) {
    hint.message = "Take the first shot: stand a few object sizes away, at the height you will walk around it, and aim "
                   "at the object.";
    return hint;
  }
  const int direction = travel_direction == 0 ? 1 : travel_direction;
  hint.azimuth_step_deg = direction * options.azimuth_step_deg * step_scale;
  hint.target.azimuth_deg = hint.azimuth_step_deg;
  hint.message = std::string("Move ") + (direction > 0 ? "right " : "left ") + FormatDeg(hint.azimuth_step_deg) +
                 " around the object, keeping height and distance, and take the next shot (the reconstruction starts "
                 "from two overlapping shots).";
  return hint;
}

Hint ComputeNextHint(const ObjectFrame& frame, const std::vector<RegisteredShot>& shots, int current,
                     const std::vector<FaceCertainty>& faces, const std::vector<int>& face_attempts,
                     const Icosahedron& icosahedron, int travel_direction, const HintOptions& options) {
  VS_CHECK(!shots.empty());
  VS_CHECK(current >= 0 && current < static_cast<int>(shots.size()));
  const RegisteredShot& now = shots[static_cast<size_t>(current)];
  Hint hint;
  hint.from_image_id = now.image_id;
  hint.from = now.pose;

  const CompletenessVerdict verdict = JudgeCompleteness(faces, face_attempts, icosahedron, options);
  if (verdict.complete) {
    hint.kind = HintKind::kComplete;
    hint.message = verdict.message;
    return hint;
  }

  const RingCoverage ring = ComputeRingCoverage(shots, current, travel_direction, options);
  const double elevation = std::clamp(ring.median_elevation_deg, options.min_elevation_deg, options.max_elevation_deg);
  if (!ring.complete && ring.frontier >= 0) {
    const RegisteredShot& anchor = shots[static_cast<size_t>(ring.frontier)];
    hint.kind = HintKind::kHorizontal;
    hint.anchor_image_id = anchor.image_id;
    hint.anchor = anchor.pose;
    hint.target.azimuth_deg = WrapDegrees(anchor.pose.azimuth_deg + travel_direction * options.azimuth_step_deg);
    hint.target.elevation_deg = elevation;
    hint.target.distance = ring.median_distance;
    FinishHint(frame, options, &hint);
    return hint;
  }

  // Replenish: the least certain reachable face, weighed by the walk to it,
  // at most max_step from the nearest registered shot.
  const Eigen::Vector3d here = PositionFromSpherical(now.pose).normalized();
  double best_score = 1e18;
  for (const FaceCertainty& face : faces) {
    if (!face.reachable || face.certainty >= options.certain_threshold) continue;
    const int attempts = face.face < static_cast<int>(face_attempts.size()) ? face_attempts[static_cast<size_t>(face.face)] : 0;
    if (attempts >= options.max_attempts_per_face) continue;
    SphericalPose aim = SphericalFromPosition(face.weakest_direction);
    aim.elevation_deg = std::clamp(aim.elevation_deg, options.min_elevation_deg, options.max_elevation_deg);
    Eigen::Vector3d direction = DirectionFromAngles(aim.azimuth_deg, aim.elevation_deg);
    int nearest = 0;
    double nearest_angle = 1e9;
    for (size_t i = 0; i < shots.size(); ++i) {
      const double angle = AngleBetweenDeg(PositionFromSpherical(shots[i].pose), direction);
      if (angle < nearest_angle) {
        nearest_angle = angle;
        nearest = static_cast<int>(i);
      }
    }
    const RegisteredShot& anchor = shots[static_cast<size_t>(nearest)];
    bool intermediate = false;
    if (nearest_angle > options.max_step_deg) {
      direction = RotateToward(PositionFromSpherical(anchor.pose).normalized(), direction, options.max_step_deg);
      intermediate = true;
    }
    const double score = face.certainty + options.travel_weight * AngleBetweenDeg(here, direction) / 180.0;
    if (score >= best_score) continue;
    best_score = score;
    hint.kind = HintKind::kReplenish;
    hint.anchor_image_id = anchor.image_id;
    hint.anchor = anchor.pose;
    hint.target = SphericalFromPosition(direction);
    hint.target.distance = ring.median_distance;
    hint.target_face = face.face;
    hint.intermediate = intermediate;
  }
  if (hint.kind != HintKind::kReplenish) {
    hint.kind = HintKind::kComplete;
    hint.message = verdict.message;
    return hint;
  }
  FinishHint(frame, options, &hint);
  hint.message = "Fill in " + icosahedron.FaceName(hint.target_face) + (hint.intermediate ? " (a waypoint toward it)" : "") +
                 ": " + DescribeMove(hint.from, hint.target, options) + ".";
  return hint;
}

}  // namespace viewsphere
