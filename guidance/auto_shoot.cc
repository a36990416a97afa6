#include "guidance/auto_shoot.h"

#include <cmath>
#include <cstdio>

namespace viewsphere {

Status AutoShootOptions::Check() const {
  if (!(tolerance_deg > 0.0 && tolerance_deg <= 180.0))
    return Status(StatusCode::kInvalidArgument, "the auto-shoot tolerance must be in (0, 180] degrees");
  if (!(tolerance_distance > 0.0 && tolerance_distance < 1.0))
    return Status(StatusCode::kInvalidArgument, "the auto-shoot distance tolerance must be in (0, 1)");
  return Status::Ok();
}

AutoShootDecision DecideAutoShoot(const LivePose* pose, const ObjectFrame* frame, const Hint& hint,
                                  const AutoShootOptions& options) {
  if (pose == nullptr) return {false, "no live pose yet"};
  if (!pose->localized) return {false, "not localized: " + pose->message};
  if (!pose->would_register) return {false, "a shot here would not register: " + pose->message};
  if (frame == nullptr) return {false, "no object frame yet"};
  if (!hint.has_target) return {true, "a shot here would register (no target yet)"};
  const SphericalPose here = frame->CameraSpherical(pose->cam_from_world);
  const double d_azimuth = WrapDegrees(hint.target.azimuth_deg - here.azimuth_deg);
  const double d_elevation = hint.target.elevation_deg - here.elevation_deg;
  const double d_distance = here.distance / hint.target.distance - 1.0;
  char text[160];
  std::snprintf(text, sizeof(text), "%.0f° azimuth, %.0f° elevation, %.0f %% distance from the hint", d_azimuth,
                d_elevation, 100.0 * d_distance);
  const bool at_target = std::abs(d_azimuth) <= options.tolerance_deg &&
                         std::abs(d_elevation) <= options.tolerance_deg &&
                         std::abs(d_distance) <= options.tolerance_distance;
  return {at_target, std::string(at_target ? "at the hint: " : "not at the hint yet: ") + text};
}

}  // namespace viewsphere
