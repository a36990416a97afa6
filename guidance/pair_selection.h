// Pair selection for matching (seed 002, section 3): a new shot is matched
// only with shots whose azimuth is within 45° of its own, plus the previous k
// shots. A shot that has not registered has no estimated azimuth, so its
// hint's (expected) azimuth stands in. This saves matching time and keeps
// look-alike sides of a symmetric object from being matched to each other.
#pragma once

#include <utility>
#include <vector>

#include "capture/status.h"
#include "guidance/reconstruction_view.h"

namespace viewsphere {

struct PairSelectionOptions {
  // Match shots whose azimuths differ by at most this.
  double max_azimuth_difference_deg = 45.0;
  // Always match the previous k shots in capture order (the person walked from there).
  int previous_shots = 2;
  // Shots above this elevation see the object from above: matched at any azimuth.
  double pole_elevation_deg = 75.0;
  Status Check() const;
};

// A shot's azimuth for pair selection: estimated when registered, else expected (hinted).
struct ShotAzimuth {
  image_id_t image_id = kInvalidImageId;
  double azimuth_deg = 0.0;
  double elevation_deg = 0.0;
  bool known = true;  // false: no azimuth at all (before any frame): matched with everything
};

// Pairs (new_shot.image_id, other) for `new_shot` against `earlier` (capture order).
std::vector<std::pair<image_id_t, image_id_t>> SelectPairs(const std::vector<ShotAzimuth>& earlier,
                                                           const ShotAzimuth& new_shot,
                                                           const PairSelectionOptions& options);

}  // namespace viewsphere
