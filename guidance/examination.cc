#include "guidance/examination.h"

#include <cmath>
#include <cstdio>

namespace viewsphere {
namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

Status ExaminationOptions::Check() const {
  if (!(max_off_axis_deg > 0.0 && max_off_axis_deg < 180.0))
    return Status(StatusCode::kInvalidArgument, "examination: max_off_axis_deg must be in (0, 180)");
  if (!(max_roll_deg > 0.0 && max_roll_deg < 180.0))
    return Status(StatusCode::kInvalidArgument, "examination: max_roll_deg must be in (0, 180)");
  if (!(max_hint_azimuth_error_deg > 0.0 && max_hint_azimuth_error_deg <= 180.0))
    return Status(StatusCode::kInvalidArgument, "examination: max_hint_azimuth_error_deg must be in (0, 180]");
  if (!(pole_elevation_deg > 0.0 && pole_elevation_deg <= 90.0))
    return Status(StatusCode::kInvalidArgument, "examination: pole_elevation_deg must be in (0, 90]");
  return Status::Ok();
}

const char* ExaminationFindingName(ExaminationFinding finding) {
  switch (finding) {
    case ExaminationFinding::kFacingAway: return "facing-away";
    case ExaminationFinding::kUpsideDown: return "upside-down";
    case ExaminationFinding::kOffHint: return "off-hint";
  }
  return "unknown";
}

bool ExaminationResult::Has(ExaminationFinding kind) const {
  for (const Finding& f : findings)
    if (f.kind == kind) return true;
  return false;
}

ExaminationResult ExamineShot(const ObjectFrame& frame, const CameraPose& camera, const Hint* hint,
                              const ExaminationOptions& options) {
  VS_CHECK(options.Check().ok());
  ExaminationResult result;
  result.pose = frame.CameraSpherical(camera.cam_from_world);
  char text[256];

  const Eigen::Vector3d center = CameraCenter(camera.cam_from_world);
  result.off_axis_deg = AngleBetweenDeg(ViewingDirection(camera.cam_from_world), frame.center - center);
  if (result.off_axis_deg > options.max_off_axis_deg) {
    std::snprintf(text, sizeof(text),
                  "the camera faced away from the object (its view was %.0f° off the object): turn toward the "
                  "object so it is in the middle of the picture and shoot again",
                  result.off_axis_deg);
    result.findings.push_back({ExaminationFinding::kFacingAway, text});
  }

  // The object's up axis in camera coordinates; its image-plane part against
  // the image's up (-y). Undefined when looking (nearly) along that axis.
  const Eigen::Vector3d up_in_camera = camera.cam_from_world.rotation * frame.Axis(2);
  const double planar = std::hypot(up_in_camera.x(), up_in_camera.y());
  if (planar > 0.1) {
    result.roll_defined = true;
    result.roll_deg = std::atan2(up_in_camera.x(), -up_in_camera.y()) * 180.0 / kPi;
    if (std::abs(result.roll_deg) > options.max_roll_deg) {
      std::snprintf(text, sizeof(text),
                    "the camera was held upside down (turned %.0f° from upright): hold it upright and shoot again",
                    std::abs(result.roll_deg));
      result.findings.push_back({ExaminationFinding::kUpsideDown, text});
    }
  }

  if (hint != nullptr && hint->has_target) {
    result.azimuth_error_deg = WrapDegrees(result.pose.azimuth_deg - hint->target.azimuth_deg);
    const bool near_pole = result.pose.elevation_deg > options.pole_elevation_deg ||
                           hint->target.elevation_deg > options.pole_elevation_deg;
    if (!near_pole && std::abs(result.azimuth_error_deg) > options.max_hint_azimuth_error_deg) {
      std::snprintf(text, sizeof(text),
                    "the shot is %.0f° %s of the hinted position (more than %.0f°): go back to the hinted position "
                    "and shoot again",
                    std::abs(result.azimuth_error_deg), result.azimuth_error_deg > 0 ? "right" : "left",
                    options.max_hint_azimuth_error_deg);
      result.findings.push_back({ExaminationFinding::kOffHint, text});
    }
  }
  bool rejecting = false;
  for (const ExaminationResult::Finding& finding : result.findings)
    rejecting = rejecting || finding.kind != ExaminationFinding::kOffHint || options.reject_off_hint;
  result.accepted = !options.strict || !rejecting;
  return result;
}

}  // namespace viewsphere
