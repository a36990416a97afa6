// What the person holding the camera must fix now, judged on every preview
// frame from measurements the loop makes anyway: the frame's brightness and
// sharpness (relative to the recent frames, as the quality gate judges shots),
// and, once the live pose is localized, where the camera is against the
// object frame and the hint: too close, too far, object not in view, facing
// away, upside down (the examinations the loop would reject the shot for).
// GL-free and cheap: the frame is downscaled before it is measured (about a
// millisecond for a 1280x720 frame on one core).
//
//   LiveFeedback feedback(options);          // one per screen: keeps the recent sharpness
//   per preview frame:  items = feedback.Evaluate(frame, &live, &object_frame, hint, &camera).items;
#pragma once

#include <deque>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/intrinsics.h"
#include "capture/status.h"
#include "guidance/examination.h"
#include "guidance/hints.h"
#include "guidance/object_frame.h"
#include "recon/sfm/live_localizer.h"

namespace viewsphere {

struct LiveFeedbackOptions {
  // Frames are measured at this width (pixels), so the cost does not grow with the camera's resolution.
  int analysis_width = 320;
  // Too dark: the mean luma (0-255) is below this ...
  double min_mean_luma = 40.0;
  // ... or more than this fraction of the pixels is at or below 5 (the
  // quality gate's max_clipped_low: a shot would be rejected as underexposed).
  double max_clipped_low = 0.25;
  // Too bright: more than this fraction of the pixels is at or above 250 (the
  // quality gate's max_clipped_high: a shot would be rejected as overexposed).
  double max_clipped_high = 0.08;
  // Blurred: the variance of the Laplacian is below this fraction of the
  // median of the recent well-exposed frames (the quality gate's
  // min_relative_sharpness), ...
  double min_relative_sharpness = 0.45;
  // ... over this many recent frames, ...
  int sharpness_history = 15;
  // ... once at least this many are known.
  int min_sharpness_history = 3;
  // Too far / too close: the camera's distance to the object centre over the
  // hint's target distance is above max / below min (the hint's words already
  // mention distance changes above 15 %; this is for a gross one).
  double max_distance_ratio = 1.5;
  double min_distance_ratio = 1.0 / 1.5;
  // Without a hint target (coverage complete): the object's apparent radius
  // (its frame's radius, projected) over half the image's shorter side is
  // above max (it does not fit: too close) or below min (too small: too far).
  double max_apparent_radius = 1.0;
  double min_apparent_radius = 0.1;
  // Horizontal field of view assumed when the camera's intrinsics are unknown
  // or for another aspect ratio, degrees.
  double assumed_horizontal_fov_deg = 60.0;
  // Facing away and upside down: the loop's examination thresholds, so the
  // screen warns exactly when a shot would be rejected for them.
  ExaminationOptions examination;
  Status Check() const;
};

enum class LiveFeedbackKind {
  kTooDark,
  kTooBright,
  kBlurred,
  kTooClose,
  kTooFar,
  kObjectNotInView,
  kFacingAway,
  kUpsideDown,
};
const char* LiveFeedbackKindName(LiveFeedbackKind kind);  // "too-dark", "too-bright", "blurred", ...

struct LiveFeedbackItem {
  LiveFeedbackKind kind = LiveFeedbackKind::kTooDark;
  std::string message;  // what is wrong and the remedy: "too dark: add light or open the aperture"
};

// The measurements behind the items (for tests, screenshots and tuning).
struct LiveFeedbackReport {
  std::vector<LiveFeedbackItem> items;  // in the order: exposure, sharpness, view, roll, distance
  double mean_luma = 0.0;               // 0-255, at analysis width
  double clipped_low = 0.0;             // fraction of pixels <= 5
  double clipped_high = 0.0;            // fraction of pixels >= 250
  double sharpness = 0.0;               // variance of Laplacian at analysis width
  double relative_sharpness = 1.0;      // over the recent median (1 without enough history)
  bool geometry = false;                // a localized pose and an object frame: the rest is valid
  double distance_ratio = 0.0;          // distance to the object centre over the hint's target distance (0: no target)
  double apparent_radius = 0.0;         // object's projected radius over half the image's shorter side
  double off_axis_deg = 0.0;            // optical axis vs direction to the object centre
  double roll_deg = 0.0;                // object up vs image up (0 when undefined)
  bool object_in_view = true;           // the object centre projects inside the image, in front of the camera
  bool Has(LiveFeedbackKind kind) const;
};

class LiveFeedback {
 public:
  explicit LiveFeedback(const LiveFeedbackOptions& options = LiveFeedbackOptions());

  // Judges one preview frame (8-bit BGR, BGRA or gray; empty: no image
  // feedback) and adds its sharpness to the recent ones when well exposed.
  // `pose` (null or not localized) and `frame` (null: no model yet) give the
  // geometric feedback; `hint` its target distance; `camera` (null: the
  // assumed field of view) the projection, scaled to the frame's size.
  LiveFeedbackReport Evaluate(const cv::Mat& preview, const LivePose* pose, const ObjectFrame* frame, const Hint& hint,
                              const CameraIntrinsics* camera);
  // Forgets the recent frames (another camera, another scene).
  void Reset() { recent_sharpness_.clear(); }
  const LiveFeedbackOptions& options() const { return options_; }

 private:
  LiveFeedbackOptions options_;
  std::deque<double> recent_sharpness_;
};

}  // namespace viewsphere
