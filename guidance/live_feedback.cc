#include "guidance/live_feedback.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "capture/stats.h"

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;

// 8-bit grey at `width` (never upscaled). Resized before the colour
// conversion so the full-size frame is read once.
cv::Mat AnalysisGray(const cv::Mat& image, int width) {
  cv::Mat small = image;
  if (image.cols > width) {
    const int height = std::max(1, static_cast<int>(std::lround(image.rows * static_cast<double>(width) / image.cols)));
    cv::resize(image, small, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  }
  cv::Mat gray;
  if (small.channels() == 3) cv::cvtColor(small, gray, cv::COLOR_BGR2GRAY);
  else if (small.channels() == 4) cv::cvtColor(small, gray, cv::COLOR_BGRA2GRAY);
  else gray = small;
  return gray;
}

std::string Format(const char* format, double value) {
  char text[256];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

// Pinhole of a `width` x `height` frame: the camera's intrinsics scaled to it
// when it has their aspect ratio, else the assumed field of view centred.
struct Pinhole {
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
};
Pinhole PinholeOf(int width, int height, const CameraIntrinsics* camera, double assumed_fov_deg) {
  Pinhole p;
  if (camera != nullptr && camera->width > 0 && camera->height > 0 && camera->Check().ok() &&
      std::abs(static_cast<double>(width) / height - static_cast<double>(camera->width) / camera->height) < 0.01) {
    const CameraIntrinsics scaled = camera->Scaled(width, height);
    p.fx = scaled.fx();
    p.fy = scaled.fy();
    p.cx = scaled.cx();
    p.cy = scaled.cy();
    return p;
  }
  p.fx = p.fy = 0.5 * width / std::tan(0.5 * assumed_fov_deg * kPi / 180.0);
  p.cx = 0.5 * width;
  p.cy = 0.5 * height;
  return p;
}

}  // namespace

Status LiveFeedbackOptions::Check() const {
  if (analysis_width < 32 || analysis_width > 4096)
    return Status(StatusCode::kInvalidArgument, "live feedback analysis_width must be in [32, 4096] pixels");
  if (!(min_mean_luma >= 0.0 && min_mean_luma < 255.0))
    return Status(StatusCode::kInvalidArgument, "live feedback min_mean_luma must be in [0, 255)");
  if (!(max_clipped_low > 0.0 && max_clipped_low <= 1.0) || !(max_clipped_high > 0.0 && max_clipped_high <= 1.0))
    return Status(StatusCode::kInvalidArgument, "live feedback clipped-pixel limits must be in (0, 1]");
  if (!(min_relative_sharpness >= 0.0 && min_relative_sharpness <= 1.0))
    return Status(StatusCode::kInvalidArgument, "live feedback min_relative_sharpness must be in [0, 1]");
  if (sharpness_history < 1 || min_sharpness_history < 1 || min_sharpness_history > sharpness_history)
    return Status(StatusCode::kInvalidArgument,
                  "live feedback needs sharpness_history >= 1 and min_sharpness_history in [1, sharpness_history]");
  if (!(min_distance_ratio > 0.0 && min_distance_ratio < 1.0 && max_distance_ratio > 1.0))
    return Status(StatusCode::kInvalidArgument, "live feedback needs 0 < min_distance_ratio < 1 < max_distance_ratio");
  if (!(min_apparent_radius > 0.0 && min_apparent_radius < max_apparent_radius))
    return Status(StatusCode::kInvalidArgument, "live feedback needs 0 < min_apparent_radius < max_apparent_radius");
  if (!(assumed_horizontal_fov_deg > 1.0 && assumed_horizontal_fov_deg < 179.0))
    return Status(StatusCode::kInvalidArgument, "live feedback assumed_horizontal_fov_deg must be in (1, 179)");
  return examination.Check();
}

const char* LiveFeedbackKindName(LiveFeedbackKind kind) {
  switch (kind) {
    case LiveFeedbackKind::kTooDark: return "too-dark";
    case LiveFeedbackKind::kTooBright: return "too-bright";
    case LiveFeedbackKind::kBlurred: return "blurred";
    case LiveFeedbackKind::kTooClose: return "too-close";
    case LiveFeedbackKind::kTooFar: return "too-far";
    case LiveFeedbackKind::kObjectNotInView: return "object-not-in-view";
    case LiveFeedbackKind::kFacingAway: return "facing-away";
    case LiveFeedbackKind::kUpsideDown: return "upside-down";
  }
  return "unknown";
}

bool LiveFeedbackReport::Has(LiveFeedbackKind kind) const {
  for (const LiveFeedbackItem& item : items)
    if (item.kind == kind) return true;
  return false;
}

LiveFeedback::LiveFeedback(const LiveFeedbackOptions& options) : options_(options) {
  const Status check = options_.Check();
  VS_CHECK_MSG(check.ok(), check.message());
}

LiveFeedbackReport LiveFeedback::Evaluate(const cv::Mat& preview, const LivePose* pose, const ObjectFrame* frame,
                                          const Hint& hint, const CameraIntrinsics* camera) {
  LiveFeedbackReport report;
  if (!preview.empty() && preview.depth() == CV_8U) {
    const cv::Mat gray = AnalysisGray(preview, options_.analysis_width);
    const double total = static_cast<double>(gray.total());
    report.mean_luma = cv::mean(gray)[0];
    report.clipped_low = cv::countNonZero(gray <= 5) / total;
    report.clipped_high = cv::countNonZero(gray >= 250) / total;
    cv::Mat laplacian;
    cv::Laplacian(gray, laplacian, CV_32F);
    cv::Scalar mean, stddev;
    cv::meanStdDev(laplacian, mean, stddev);
    report.sharpness = stddev[0] * stddev[0];
    if (static_cast<int>(recent_sharpness_.size()) >= options_.min_sharpness_history) {
      const double median = Median(std::vector<double>(recent_sharpness_.begin(), recent_sharpness_.end()));
      report.relative_sharpness = median > 0.0 ? report.sharpness / median : 1.0;
    }
    const bool too_dark = report.mean_luma < options_.min_mean_luma || report.clipped_low > options_.max_clipped_low;
    const bool too_bright = report.clipped_high > options_.max_clipped_high;
    if (too_dark) report.items.push_back({LiveFeedbackKind::kTooDark, "too dark: add light or open the aperture"});
    if (too_bright)
      report.items.push_back(
          {LiveFeedbackKind::kTooBright,
           Format("too bright: %.0f%% of the picture is white; lower the exposure or avoid direct light",
                  100.0 * report.clipped_high)});
    // A dark or clipped frame says nothing about focus: it is neither judged
    // nor part of the reference, as in the quality gate.
    if (!too_dark && !too_bright) {
      if (report.relative_sharpness < options_.min_relative_sharpness)
        report.items.push_back({LiveFeedbackKind::kBlurred,
                                Format("blurred: hold still (sharpness %.2f\u00d7 the recent frames)",
                                       report.relative_sharpness)});
      recent_sharpness_.push_back(report.sharpness);
      while (static_cast<int>(recent_sharpness_.size()) > options_.sharpness_history) recent_sharpness_.pop_front();
    }
  }

  if (pose == nullptr || !pose->localized || frame == nullptr) return report;
  report.geometry = true;
  const Rigid3d& cam_from_world = pose->cam_from_world;

  // Facing away and upside down exactly as the loop examines a registered shot.
  CameraPose camera_pose;
  camera_pose.cam_from_world = cam_from_world;
  const ExaminationResult examined = ExamineShot(*frame, camera_pose, nullptr, options_.examination);
  report.off_axis_deg = examined.off_axis_deg;
  report.roll_deg = examined.roll_deg;

  // Where the object centre lands in the frame (COLMAP's pixel convention:
  // the image spans [0, width] x [0, height]).
  const int width = !preview.empty() ? preview.cols : (camera != nullptr ? camera->width : 0);
  const int height = !preview.empty() ? preview.rows : (camera != nullptr ? camera->height : 0);
  const Eigen::Vector3d center_in_camera = cam_from_world * frame->center;
  const double distance = center_in_camera.norm();
  if (width > 0 && height > 0) {
    const Pinhole pinhole = PinholeOf(width, height, camera, options_.assumed_horizontal_fov_deg);
    if (center_in_camera.z() <= 0.0) {
      report.object_in_view = false;
    } else {
      const double u = pinhole.fx * center_in_camera.x() / center_in_camera.z() + pinhole.cx;
      const double v = pinhole.fy * center_in_camera.y() / center_in_camera.z() + pinhole.cy;
      report.object_in_view = u >= 0.0 && u <= width && v >= 0.0 && v <= height;
    }
    // Apparent radius: the tangent cone of the object's ball; inside the ball it fills the picture.
    const double focal = 0.5 * (pinhole.fx + pinhole.fy);
    report.apparent_radius = distance > frame->radius
                                 ? focal * frame->radius / std::sqrt(distance * distance - frame->radius * frame->radius) /
                                       (0.5 * std::min(width, height))
                                 : HUGE_VAL;
  }

  if (examined.Has(ExaminationFinding::kFacingAway)) {
    // Implies the object is (nearly) out of view: one line says both.
    report.items.push_back({LiveFeedbackKind::kFacingAway,
                            Format("facing away from the object (%.0f\u00b0 off): turn the camera toward it",
                                   examined.off_axis_deg)});
  } else if (!report.object_in_view) {
    report.items.push_back({LiveFeedbackKind::kObjectNotInView, "object not in view: turn the camera toward the object"});
  }
  if (examined.Has(ExaminationFinding::kUpsideDown))
    report.items.push_back({LiveFeedbackKind::kUpsideDown,
                            Format("upside down: turn the camera over (held %.0f\u00b0 from upright)",
                                   std::abs(examined.roll_deg))});

  if (hint.has_target && hint.target_distance_sfm > 0.0) {
    report.distance_ratio = distance / hint.target_distance_sfm;
    if (report.distance_ratio < options_.min_distance_ratio)
      report.items.push_back({LiveFeedbackKind::kTooClose,
                              Format("too close: step back (to about %.1f\u00d7 your distance from the object)",
                                     1.0 / report.distance_ratio)});
    else if (report.distance_ratio > options_.max_distance_ratio)
      report.items.push_back({LiveFeedbackKind::kTooFar,
                              Format("too far: move closer (to about %.0f%% of your distance from the object)",
                                     100.0 / report.distance_ratio)});
  } else if (report.apparent_radius > 0.0) {
    if (report.apparent_radius > options_.max_apparent_radius)
      report.items.push_back(
          {LiveFeedbackKind::kTooClose, "too close: step back until the whole object fits in the picture"});
    else if (report.apparent_radius < options_.min_apparent_radius)
      report.items.push_back({LiveFeedbackKind::kTooFar, "too far: move closer, the object is small in the picture"});
  }
  return report;
}

}  // namespace viewsphere
