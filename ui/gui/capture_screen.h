// The capture screen, drawn from plain data the live loop already has: the
// camera image with the hint arrow (from where the live pose says the camera
// is toward the hint's target), whether a shot here would register, the
// person's feedback, the certainty icosahedron turning with the live pose,
// the last shot's outcome, coverage progress and the strip of shots; and the
// buttons and keys (shoot, auto, undo, finish). The screen never waits for
// the SfM: it draws whatever the loop last reported.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "capture/session_store.h"
#include "guidance/hints.h"
#include "guidance/icosahedron.h"
#include "guidance/live_feedback.h"
#include "guidance/object_frame.h"
#include "recon/sfm/live_localizer.h"
#include "ui/gui/imgui_layer.h"
#include "ui/gui/scene_renderer.h"

namespace viewsphere {

struct HintArrowOptions {
  // An arrow at full length stands for this angle (seen from the object
  // centre) between where the camera is and the hint's target.
  double full_length_deg = 45.0;
  // Shortest arrow still drawn (fraction of the full length).
  double min_length_fraction = 0.15;
  // Within this angle and distance ratio the camera is at the target.
  double at_target_deg = 4.0;
  double at_target_distance_ratio = 0.1;
  Status Check() const;
};

// Where to move, in the live camera's own image: the displacement from the
// camera centre to the hint's target centre expressed in the camera frame
// (x right, y down), so a camera held rolled or upside down gets an arrow
// that points where the person must go in what they see.
struct HintArrow {
  bool valid = false;            // a localized live pose and a hint with a target
  bool at_target = false;        // close enough: shoot
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();  // unit, image axes (x right, y down)
  double length_fraction = 0.0;  // (0, 1]: angle still to go over full_length_deg, at least the minimum
  double angle_to_target_deg = 0.0;
  std::string words;             // DescribeMove's "move right 25° around the object, ..."
};
HintArrow ComputeHintArrow(const Rigid3d& live_cam_from_world, const ObjectFrame& frame, const Hint& hint,
                           const HintOptions& hint_options, const HintArrowOptions& options = {});

struct ShotTile {
  int id = 0;
  ShotStatus status = ShotStatus::kCaptured;
  std::string reason;
  cv::Mat thumbnail;  // BGR; empty = not loaded
};

// The shot's thumbnail (160 px wide) from its file in the session; empty when unreadable.
cv::Mat LoadShotThumbnail(const std::string& session_dir, const ShotRecord& shot);
// "shot 7 failed: <reason>", as the screen says it.
std::string ShotOutcomeLine(const ShotRecord& shot);

struct CaptureScreenData {
  cv::Mat preview;  // the camera's latest frame, BGR
  std::optional<LivePose> live;
  bool has_frame = false;
  ObjectFrame frame;
  Hint hint;
  HintOptions hint_options;
  std::vector<FaceCertainty> faces;  // 20 when has_frame
  // The last shot: what happened, in words, until the next shot.
  std::optional<ShotStatus> last_status;
  std::string last_message;
  std::vector<ShotTile> shots;
  // What a person must fix now ("too dark: ...", "blurred: hold still", ...),
  // from guidance's LiveFeedback of the preview and the live pose.
  std::vector<LiveFeedbackItem> feedback;
  bool auto_shoot = false;
  bool complete = false;
  // The loop can take a shot back out of the model (Undo, a tile's remove);
  // drawn disabled otherwise.
  bool can_remove_shots = false;
};

struct CaptureScreenActions {
  bool shoot = false;        // Shoot button or space
  bool toggle_auto = false;  // Auto button or 'a'
  bool undo = false;         // Undo last shot or 'u'
  bool finish = false;       // Finish or 'f'
  int remove_shot = -1;      // a tile's remove (right click)
};

// Where things were drawn on the last frame, for scripts and tests (pixels,
// top-left origin).
struct CaptureScreenLayout {
  Eigen::AlignedBox2d preview;        // the camera image
  Eigen::AlignedBox2d banner;         // would / would not register
  Eigen::AlignedBox2d icosahedron;    // the 3D widget
  Eigen::AlignedBox2d shoot_button, auto_button, undo_button, finish_button;
  std::vector<Eigen::AlignedBox2d> tiles;  // one per shot, as in data.shots
  std::vector<Eigen::AlignedBox2d> feedback_lines;  // one per item, as in data.feedback (text and its backdrop)
  ViewCamera icosahedron_view;        // how the widget was drawn (its own pixels)
  HintArrow arrow;                    // what the arrow showed
  Eigen::Vector2d arrow_tail = Eigen::Vector2d::Zero(), arrow_head = Eigen::Vector2d::Zero();
};

// Colours the tests read back (RGB 0-255).
Eigen::Vector3i ArrowColor();
Eigen::Vector3i WouldRegisterColor();
Eigen::Vector3i WouldNotRegisterColor();
Eigen::Vector3i FeedbackColor();  // the feedback lines' text
Eigen::Vector3i StatusColor(ShotStatus status);

class CaptureScreen {
 public:
  // `layer` and `renderer` draw in the same GlContext; not owned.
  CaptureScreen(ImGuiLayer* layer, SceneRenderer* renderer);

  // One frame of `width` x `height`: the picture (headless) and what the
  // person asked for in it.
  struct Frame {
    cv::Mat image;
    CaptureScreenActions actions;
  };
  StatusOr<Frame> Draw(const CaptureScreenData& data, const GuiInput& input, int width, int height);
  const CaptureScreenLayout& layout() const { return layout_; }

 private:
  ImGuiLayer* layer_;
  SceneRenderer* renderer_;
  CaptureScreenLayout layout_;
};

}  // namespace viewsphere
