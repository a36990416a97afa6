// Examinations of a registered shot (seed 002, section 3.1): a shot that faces
// away from the object, is held upside down, or lies more than 60° of azimuth
// from its hint is a wrong position and is rejected. Moving forward or backward
// is not examined: such shots still help the model.
#pragma once

#include <string>
#include <vector>

#include "capture/status.h"
#include "guidance/hints.h"
#include "guidance/object_frame.h"
#include "guidance/reconstruction_view.h"

namespace viewsphere {

struct ExaminationOptions {
  // Facing away: the optical axis is more than this from the direction to the object centre.
  double max_off_axis_deg = 50.0;
  // Upside down: the object's up, seen in the image, is rotated more than this
  // from the image's up (90° = portrait, still fine).
  double max_roll_deg = 110.0;
  // Off hint: the shot's azimuth differs from the hinted one by more than this.
  // Seed 002 uses 60°, above its 45° matching window.
  double max_hint_azimuth_error_deg = 60.0;
  // Above this elevation (shot or hint) azimuth is unstable: no off-hint test.
  double pole_elevation_deg = 75.0;
  // false: report the findings but accept the shot (baselines).
  bool strict = true;
  // false: an off-hint shot is reported but accepted (replays: their shots
  // were not taken for our hints); facing away and upside down still reject.
  bool reject_off_hint = true;
  Status Check() const;
};

enum class ExaminationFinding { kFacingAway, kUpsideDown, kOffHint };
const char* ExaminationFindingName(ExaminationFinding finding);  // "facing-away", "upside-down", "off-hint"

struct ExaminationResult {
  bool accepted = true;
  struct Finding {
    ExaminationFinding kind;
    std::string message;  // plain words: what was wrong and what to do
  };
  std::vector<Finding> findings;
  double off_axis_deg = 0.0;        // optical axis vs direction to the object centre
  double roll_deg = 0.0;            // object up vs image up, signed; 0 when undefined (looking along z)
  bool roll_defined = false;
  double azimuth_error_deg = 0.0;   // shot azimuth - hinted azimuth, wrapped; 0 without a hint target
  SphericalPose pose;               // of the shot in the frame
  bool Has(ExaminationFinding kind) const;
};

// Examines registered shot `camera` in `frame`. `hint` (may be null) is the
// hint the shot was taken for; the off-hint test needs its target.
ExaminationResult ExamineShot(const ObjectFrame& frame, const CameraPose& camera, const Hint* hint,
                              const ExaminationOptions& options);

}  // namespace viewsphere
