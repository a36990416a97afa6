#include "guidance/pair_selection.h"

#include <cmath>

#include "guidance/object_frame.h"

namespace viewsphere {

Status PairSelectionOptions::Check() const {
  if (!(max_azimuth_difference_deg > 0.0 && max_azimuth_difference_deg <= 180.0))
    return Status(StatusCode::kInvalidArgument, "pair selection: max_azimuth_difference_deg must be in (0, 180]");
  if (previous_shots < 0) return Status(StatusCode::kInvalidArgument, "pair selection: previous_shots must be >= 0");
  if (!(pole_elevation_deg > 0.0 && pole_elevation_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "pair selection: pole_elevation_deg must be in (0, 90]");
  return Status::Ok();
}

std::vector<std::pair<image_id_t, image_id_t>> SelectPairs(const std::vector<ShotAzimuth>& earlier,
                                                           const ShotAzimuth& new_shot,
                                                           const PairSelectionOptions& options) {
  VS_CHECK(options.Check().ok());
  std::vector<std::pair<image_id_t, image_id_t>> pairs;
  const size_t n = earlier.size();
  for (size_t i = 0; i < n; ++i) {
    const ShotAzimuth& other = earlier[i];
    if (other.image_id == new_shot.image_id) continue;
    const bool recent = i + static_cast<size_t>(options.previous_shots) >= n;
    const bool unknown = !other.known || !new_shot.known;
    const bool polar = other.elevation_deg > options.pole_elevation_deg || new_shot.elevation_deg > options.pole_elevation_deg;
    const bool close =
        std::abs(WrapDegrees(other.azimuth_deg - new_shot.azimuth_deg)) <= options.max_azimuth_difference_deg;
    if (recent || unknown || polar || close) pairs.emplace_back(new_shot.image_id, other.image_id);
  }
  return pairs;
}

}  // namespace viewsphere
