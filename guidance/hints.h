// Where to shoot next (seed 002, section 3.1): horizontal hints first, a fixed
// azimuth step around the object at the ring's elevation and distance in one
// direction of travel; once the ring is closed, replenish hints toward the
// least certain reachable face, never farther than one step from an existing
// shot so the new shot still matches; then a completeness verdict.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/status.h"
#include "guidance/icosahedron.h"
#include "guidance/object_frame.h"
#include "guidance/reconstruction_view.h"

namespace viewsphere {

struct HintOptions {
  // Horizontal step around the object. Must stay below the pair selection's
  // matching window (seed 002: 45°) so consecutive shots are matched.
  double azimuth_step_deg = 30.0;
  // The ring is closed when no azimuth gap between ring shots is wider than this.
  double ring_max_gap_deg = 45.0;
  // Shots above this elevation are not ring shots (azimuth is unstable near the pole).
  double ring_max_elevation_deg = 60.0;
  // A replenish target is at most this far (angle seen from the centre) from
  // the nearest registered shot; a farther face gets an intermediate target.
  double max_step_deg = 30.0;
  // A face is covered when its certainty reaches this.
  double certain_threshold = 0.6;
  // Replenish picks the face minimising certainty + travel_weight * (angle
  // from the current shot / 180°): the least certain, nearer ones first.
  double travel_weight = 0.3;
  // Replenish shots aimed at one face before it is given up as uncoverable
  // (too few features there); listed in the verdict.
  int max_attempts_per_face = 4;
  // Hinted elevations are clamped into [min, max] (what a person can reach).
  double min_elevation_deg = 0.0;
  double max_elevation_deg = 75.0;
  // Words mention a change only above these amounts.
  double words_azimuth_deg = 5.0;
  double words_elevation_deg = 5.0;
  double words_distance_ratio = 0.15;
  Status Check() const;
};

enum class HintKind {
  kStart,          // no reconstruction yet: take the initial shots
  kHorizontal,     // next azimuth step around the object
  kReplenish,      // toward the least certain reachable face
  kReshootCloser,  // triage (far distance): the failed hint with a shorter step
  kStepBack,       // triage (lack of geometry): step back at the local farthest distance
  kComplete,       // nothing left to shoot
};
const char* HintKindName(HintKind kind);  // "start", "horizontal", ...

struct Hint {
  HintKind kind = HintKind::kStart;
  // False for kStart (no frame yet: only the signed azimuth step is known) and kComplete.
  bool has_target = false;
  // The person's current position: the most recent registered shot.
  image_id_t from_image_id = kInvalidImageId;
  SphericalPose from;
  // The registered shot the step is measured from (ring frontier, or the shot
  // nearest a replenish target); triage shortens the step toward it.
  image_id_t anchor_image_id = kInvalidImageId;
  SphericalPose anchor;
  SphericalPose target;                                     // object frame, distance in object radii
  double target_distance_sfm = 0.0;                         // the same distance in SfM units
  Eigen::Vector3d target_center_sfm = Eigen::Vector3d::Zero();  // where to stand, SfM gauge
  Eigen::Vector3d look_at_sfm = Eigen::Vector3d::Zero();        // what to aim at (object centre), SfM gauge
  Eigen::Vector3d arrow = Eigen::Vector3d::Zero();          // target - current position, object frame (radii)
  double azimuth_step_deg = 0.0;  // signed azimuth change from the current position (+ = right)
  double step_scale = 1.0;        // 1, or shortened after consecutive failures
  int target_face = -1;           // kReplenish: the face it fills
  bool intermediate = false;      // kReplenish: a waypoint toward a face more than max_step away
  std::string message;            // plain words for the person
  // The move in words without what went wrong before it ("Shot rejected:
  // ..."), so that a hint repeated after a rejection says the reason once.
  std::string move_message;
};

// A registered shot in the object frame, in capture order.
struct RegisteredShot {
  image_id_t image_id = kInvalidImageId;
  SphericalPose pose;
};

struct RingCoverage {
  bool complete = false;       // no gap between ring shots wider than ring_max_gap_deg
  double max_gap_deg = 360.0;  // widest azimuth gap between ring shots
  int num_ring_shots = 0;
  // Index (into the shots) of the ring shot reached from the current one by
  // walking in the travel direction over gaps no wider than ring_max_gap_deg.
  int frontier = -1;
  double median_elevation_deg = 0.0;  // of the ring shots
  double median_distance = 0.0;       // of all registered shots, object radii
};

// `current` indexes the person's current shot in `shots`; `travel_direction` is +1 or -1.
RingCoverage ComputeRingCoverage(const std::vector<RegisteredShot>& shots, int current, int travel_direction,
                                 const HintOptions& options);

struct CompletenessVerdict {
  bool complete = false;               // every reachable face is covered
  bool finished = false;               // nothing left to hint (complete, or the rest given up)
  std::vector<int> missing_faces;      // reachable faces still below the threshold
  std::vector<int> given_up_faces;     // reachable faces that stayed uncovered after max_attempts_per_face
  std::vector<int> unreachable_faces;  // faces pointing into the support plane
  // Covered faces whose points alone leave them below the threshold: only the
  // silhouettes (CertaintyOptions::silhouette_views_per_sample) cover them.
  std::vector<int> silhouette_only_faces;
  std::string message;
};

CompletenessVerdict JudgeCompleteness(const std::vector<FaceCertainty>& faces, const std::vector<int>& face_attempts,
                                      const Icosahedron& icosahedron, const HintOptions& options);

// The hint before any reconstruction exists: `shots_taken` shots so far.
Hint StartHint(int shots_taken, int travel_direction, double step_scale, const HintOptions& options);

// The next hint. `current` indexes the person's current shot in `shots`,
// `face_attempts` counts replenish shots per face (size 20).
Hint ComputeNextHint(const ObjectFrame& frame, const std::vector<RegisteredShot>& shots, int current,
                     const std::vector<FaceCertainty>& faces, const std::vector<int>& face_attempts,
                     const Icosahedron& icosahedron, int travel_direction, const HintOptions& options);

// Fills a hint's SfM target, arrow, azimuth step and words from its `from` and `target`.
void FinishHint(const ObjectFrame& frame, const HintOptions& options, Hint* hint);

// "move right 30° around the object, raise the camera 20°, step back".
std::string DescribeMove(const SphericalPose& from, const SphericalPose& to, const HintOptions& options);

}  // namespace viewsphere
