// The capture screen, drawn from plain data the live loop already has: the
// camera image with the hint arrow (from where the live pose says the camera
// is toward the hint's target), whether a shot here would register, the
// person's feedback, the certainty icosahedron turning with the live pose,
// the last shot's outcome, coverage progress and the strip of shots; and the
// buttons and keys (shoot, auto, undo, finish). The screen never waits for
// the SfM: it draws whatever the loop last reported.
#pragma once

#include <cstdint>
#include <memory>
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
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/live_localizer.h"
#include "ui/gui/figures.h"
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
  // The names the model may know the shot by: its file in the session
  // ("0001.jpg") and the source's name for it ("kermit001.jpg").
  std::string file_name;
  std::string source_name;
};

// The shot's thumbnail (160 px wide) from its file in the session; empty when unreadable.
cv::Mat LoadShotThumbnail(const std::string& session_dir, const ShotRecord& shot);
// "shot 7 failed: <reason>", as the screen says it.
std::string ShotOutcomeLine(const ShotRecord& shot);

// What the small 3D view shows: the sparse model's points (SfM frame, their
// colours) and the registered cameras' frusta.
struct CaptureModelView {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3f> colors;  // RGB [0, 1], one per point
  std::vector<FigureCamera> cameras;
};

// The view of `model`: at most `max_points` of its points (a regular stride
// through them, so the shape stays) and every registered image's frustum.
CaptureModelView ModelViewOf(const SparseModel& model, size_t max_points = 20000);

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
  // The small 3D view (null: no model yet). Shared, not copied: the live
  // screen builds its data every frame and the model changes once a shot.
  // `model_revision` changes whenever the model does; the view is redrawn
  // only then or when the live pose moves.
  std::shared_ptr<const CaptureModelView> model;
  uint64_t model_revision = 0;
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
  Eigen::AlignedBox2d model_view;     // the small 3D view of the model (empty when the panel has no room)
  Eigen::AlignedBox2d shoot_button, auto_button, undo_button, finish_button;
  std::vector<Eigen::AlignedBox2d> tiles;  // one per shot, as in data.shots
  std::vector<Eigen::AlignedBox2d> feedback_lines;  // one per item, as in data.feedback (text and its backdrop)
  ViewCamera icosahedron_view;        // how the widget was drawn (its own pixels)
  ViewCamera model_view_camera;       // how the model view was drawn (its own pixels, shown 1:1 in model_view)
  int model_view_cameras = 0;         // registered frusta drawn there (the live one not counted)
  int model_view_points = 0;
  HintArrow arrow;                    // what the arrow showed
  Eigen::Vector2d arrow_tail = Eigen::Vector2d::Zero(), arrow_head = Eigen::Vector2d::Zero();
};

// Colours the tests read back (RGB 0-255).
Eigen::Vector3i ArrowColor();
Eigen::Vector3i WouldRegisterColor();
Eigen::Vector3i WouldNotRegisterColor();
Eigen::Vector3i FeedbackColor();  // the feedback lines' text
Eigen::Vector3i StatusColor(ShotStatus status);
Eigen::Vector3i ModelViewCameraColor();  // a registered shot's frustum in the model view
Eigen::Vector3i ModelViewLiveColor();    // the live camera's frustum there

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
  // The model view, rendered when what it shows changed (not every frame).
  struct ModelViewKey {
    const CaptureModelView* model = nullptr;
    uint64_t revision = 0;
    bool live = false;
    Rigid3d live_cam_from_world;
    Eigen::Vector3d center = Eigen::Vector3d::Zero();
    Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
    int width = 0, height = 0;
    bool operator==(const ModelViewKey& other) const;
  };
  StatusOr<cv::Mat> ModelViewImage(const CaptureScreenData& data, int width, int height);

  ImGuiLayer* layer_;
  SceneRenderer* renderer_;
  CaptureScreenLayout layout_;
  std::optional<ModelViewKey> model_view_key_;
  cv::Mat model_view_image_;
  ViewCamera model_view_camera_;
  int model_view_cameras_ = 0, model_view_points_ = 0;
};

}  // namespace viewsphere
