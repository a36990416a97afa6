// When an automatic trigger (`capture --auto`, the window's auto-shoot) takes
// a shot: the live pose is localized, predicts that a shot would register, and
// stands at the hint's target within the tolerances. Plain data in, a decision
// and its reason out, so the CLI and the window decide the same way.
#pragma once

#include <string>

#include "capture/status.h"
#include "guidance/hints.h"
#include "guidance/object_frame.h"
#include "recon/sfm/live_localizer.h"

namespace viewsphere {

struct AutoShootOptions {
  // Azimuth and elevation from the hint's target, degrees.
  double tolerance_deg = 10.0;
  // Relative distance from the hint's target: |distance / target - 1|.
  double tolerance_distance = 0.2;
  Status Check() const;
};

struct AutoShootDecision {
  bool shoot = false;
  std::string reason;  // why (not), in plain words
};

// `pose` is the latest live pose (nullptr: none yet), `frame` the object frame
// (nullptr: none yet). A hint without a target (the start) accepts any place
// where a shot would register.
AutoShootDecision DecideAutoShoot(const LivePose* pose, const ObjectFrame* frame, const Hint& hint,
                                  const AutoShootOptions& options);

}  // namespace viewsphere
