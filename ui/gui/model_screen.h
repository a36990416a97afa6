// The model screen (after Finish, or `viewsphere gui --session DIR`): the
// session's sparse cloud, dense cloud, cleaned cloud and mesh with the cameras,
// orbit / pan / zoom and views along the object frame's axes; seed 002's
// cleanup tools by mouse (delete plane from three picked points or the table
// plane, lasso keep / delete, delete box) with undo / redo on a CloudEditor
// whose edit list is the very SESSION/dense/edits.json `viewsphere clean
// --edits` replays; the two-point measure in mm from measure.json's scale;
// and the steps (dense, clean, mesh, measure, export) run as `viewsphere`
// subprocesses with progress and Cancel while the screen stays responsive.
// The shots view (key 5) shows one registered shot with its mask and takes
// the co-segmentation's strokes by mouse (SESSION/masks/scribbles.json, the
// file `viewsphere segment --scribbles` reads).
#pragma once

#include <array>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "capture/status.h"
#include "recon/cloud/edits.h"
#include "recon/measure/scale.h"
#include "recon/segment/strokes.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/object_volume.h"
#include "ui/gui/imgui_layer.h"
#include "ui/gui/scene.h"
#include "ui/gui/scene_renderer.h"
#include "ui/gui/step_runner.h"

namespace open3d::geometry {
class PointCloud;
class TriangleMesh;
}  // namespace open3d::geometry

namespace viewsphere {

// What the screen shows of a session, read from its files.
struct ModelLayers {
  std::string session_dir;
  SparseModel model;                      // SESSION/model
  std::optional<ObjectVolume> volume;     // SESSION/model/object.json
  std::shared_ptr<const open3d::geometry::PointCloud> fused;    // dense/fused.ply (the edits' input)
  std::shared_ptr<const open3d::geometry::TriangleMesh> mesh;   // mesh/mesh.ply, else hull/hull.ply
  std::string mesh_source;                // which of the two ("" = none)
  std::map<image_id_t, std::string> image_paths;  // every registered shot's file (the shots view)
  // SESSION/masks/<name>.png of the model images (keep_masks edits; empty without masks).
  SessionMasks masks;
  std::optional<ScaleEstimate> scale;     // measure.json's scale
  // measure.json's dimensions (width, depth, height), mm, when measured with a scale.
  std::optional<Eigen::Vector3d> dimensions_mm;
  // The edit list the editor started from ("" = none): dense/edits.json, else
  // dense/clean_edits.json (what the last `clean` applied).
  std::string edits_source;
  std::vector<std::string> notes;         // what could not be read, in words
};

// kNotFound naming the folder when it holds no model (run capture first);
// files after the model that are missing are left empty, damaged ones noted.
StatusOr<ModelLayers> LoadModelLayers(const std::string& session_dir);

enum class ModelLayer { kSparse = 0, kDense = 1, kCleaned = 2, kMesh = 3 };
const char* ModelLayerName(ModelLayer layer);

enum class ModelTool { kOrbit, kPlane, kLassoDelete, kLassoKeep, kBox, kMeasure };
const char* ModelToolName(ModelTool tool);

struct ModelScreenOptions {
  // Points drawn while the view moves (level of detail; 0 = all); every point
  // once it has been still for `still_after_s`.
  int moving_points = 60000;
  double still_after_s = 0.25;
  // A click picks the front-most point within this many pixels.
  double pick_radius_px = 10.0;
  // Degrees of orbit per pixel of drag.
  double orbit_deg_per_px = 0.4;
  // The `viewsphere` executable that runs the steps ("" = this process's own
  // executable, /proc/self/exe).
  std::string viewsphere_binary;
  // The shots view's pen: its width at the start (image pixels, strokes.h's
  // default) and what + / - change it by.
  double pen_width_px = 9.0;
  double pen_step_px = 2.0;
  Status Check() const;
};

// The orbit camera of the viewer: around `target`, the object frame's axes
// as the columns of `world_from_frame` (z up).
struct OrbitView {
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_frame = Eigen::Matrix3d::Identity();
  double radius = 1.0;  // of what should fit the view
  double azimuth_deg = -60.0, elevation_deg = 25.0;
  double zoom = 1.0;    // > 1 closer
  ViewCamera Camera(int width, int height) const;
};

// The viewer's starting view of `layers` (its object frame, or the cameras').
OrbitView DefaultOrbitView(const ModelLayers& layers);

// Where things were drawn on the last frame (pixels, top-left origin).
struct ModelScreenLayout {
  Eigen::AlignedBox2d viewport;  // the 3D view
  ViewCamera view;               // how it was drawn (pixels relative to viewport.min())
  std::vector<std::pair<std::string, Eigen::AlignedBox2d>> buttons;  // label -> box
  // The shots view: where the shot's image was drawn (aspect kept, centred in
  // the viewport); empty outside the shots view or without a picture.
  Eigen::AlignedBox2d shot_rect;
};

// The shots view's mapping between window positions and a shot's pixels
// (COLMAP's convention: pixel (c, r) covers [c, c + 1) x [r, r + 1)) for an
// image of `image_size` drawn into `rect`.
Eigen::Vector2d ShotPixelFromWindow(const Eigen::AlignedBox2d& rect, cv::Size image_size,
                                    const Eigen::Vector2d& window);
Eigen::Vector2d WindowFromShotPixel(const Eigen::AlignedBox2d& rect, cv::Size image_size,
                                    const Eigen::Vector2d& pixel);
// The largest box of `image_size`'s aspect centred in `area`.
Eigen::AlignedBox2d FitImageRect(const Eigen::AlignedBox2d& area, cv::Size image_size);

// A two-point measurement.
struct Measurement {
  std::vector<Eigen::Vector3d> picks;  // 0, 1 or 2 points, model coordinates
  double distance_units = 0.0;         // with two picks
  std::optional<double> distance_mm;   // with a scale
  double sigma_mm = 0.0;               // 1-sigma, from the scale's uncertainty
};

class ModelScreen {
 public:
  // Loads `session_dir` and replays its edit list; `layer` and `renderer`
  // draw in the same GlContext (not owned).
  static StatusOr<std::unique_ptr<ModelScreen>> Open(const std::string& session_dir, const ModelScreenOptions& options,
                                                     ImGuiLayer* layer, SceneRenderer* renderer);
  ~ModelScreen();

  struct Frame {
    cv::Mat image;
    bool quit = false;  // the person asked to close (q)
  };
  StatusOr<Frame> Draw(const GuiInput& input, int width, int height);

  const ModelScreenLayout& layout() const { return layout_; }
  const ModelLayers& layers() const { return layers_; }
  const CloudEditor* editor() const { return editor_.get(); }
  ModelLayer layer() const { return layer_; }
  ModelTool tool() const { return tool_; }
  const OrbitView& orbit() const { return orbit_; }
  const Measurement& measurement() const { return measurement_; }
  // The box tool's box and the plane the plane tool would remove (from three
  // picks or the table), as drawn.
  const DeleteBoxEdit& box() const { return box_; }
  const std::optional<DeletePlaneEdit>& plane() const { return plane_; }
  // Points drawn in the last frame (fewer than the layer's while moving).
  size_t points_drawn() const { return points_drawn_; }
  // The step running or last run.
  const StepRunner& steps() const { return *steps_; }
  // Writes SESSION/dense/edits.json (the editor's edit list), atomically.
  Status SaveEdits();
  // What the screen last said (an error, a step's end), for scripts and tests.
  const std::string& message() const { return message_; }

  // The shots view (key 5, or the "5 shots" button): one registered shot at a
  // time, in the model's image order ([ and ] step through them).
  bool shots_view() const { return shots_view_; }
  int shot_count() const { return static_cast<int>(shot_ids_.size()); }
  int shot_index() const { return shot_index_; }
  // The shown shot's model image name ("" without registered shots).
  std::string shot_name() const;
  // Its picture as read and its mask (SESSION/masks/<name>.png) as shown;
  // empty when not loaded yet, or for the mask when there is none.
  const cv::Mat& shot_image() const { return shot_image_; }
  const cv::Mat& shot_mask() const { return shot_mask_; }
  // Every stroke drawn (all shots, oldest first) and the pen.
  const std::vector<Stroke>& strokes() const { return strokes_; }
  StrokeLabel pen_label() const { return pen_label_; }
  double pen_width_px() const { return pen_width_px_; }
  // SESSION/masks/scribbles.json: written after every stroke and undo, read
  // when the screen opens.
  std::string ScribblesPath() const;
  Status SaveStrokes();

 private:
  ModelScreen(ModelScreenOptions options, ImGuiLayer* layer, SceneRenderer* renderer);
  Status Reload();
  // cleaned_points_ from the editor's kept points (after every edit, undo, redo).
  void RefreshCleanedPoints();
  void ApplyEdit(const CloudEdit& edit);
  std::optional<Eigen::Vector3d> Pick(const Eigen::Vector2d& pixel) const;
  // The points of the current layer (full detail), model coordinates.
  const std::vector<Eigen::Vector3d>& LayerPoints() const;
  void RebuildScene(bool moving);
  void UpdateObjectBox();
  void HandleViewport(const GuiInput& input, const Eigen::AlignedBox2d& viewport);
  void DrawOverlays(const Eigen::AlignedBox2d& viewport);
  void DrawPanel(const GuiInput& input, bool* quit);
  void StartStep(const std::string& step);
  void OnStepFinished();
  DeletePlaneEdit TablePlane() const;
  // The shots view: the strokes file read at Open (a damaged one is noted and
  // kept aside when the first stroke is saved over it), the shown shot's
  // image and mask read when it changes, its picture (the mask blended in),
  // the mouse turned into strokes, the overlays drawn.
  void LoadStrokes();
  void ShowShot(int index);
  void LoadShot();
  void HandleShots(const GuiInput& input);
  void DrawShot(const Eigen::AlignedBox2d& viewport);
  void DrawShotsPanel();
  // An ImGui button across the panel (or half of it, two to a row: the
  // panel must hold every step and Cancel), recorded in the layout.
  bool PanelButton(const std::string& label, bool enabled = true, bool half = false);
  void UndoStroke();

  ModelScreenOptions options_;
  ImGuiLayer* imgui_;
  SceneRenderer* renderer_;
  ModelLayers layers_;
  std::unique_ptr<CloudEditor> editor_;
  std::vector<Eigen::Vector3d> sparse_points_;
  std::vector<Eigen::Vector3f> sparse_colors_;
  std::vector<Eigen::Vector3d> cleaned_points_;  // editor's result, refreshed after each edit
  std::vector<Eigen::Vector3d> mesh_points_;
  ModelLayer layer_ = ModelLayer::kSparse;
  ModelTool tool_ = ModelTool::kOrbit;
  bool show_cameras_ = true;
  OrbitView orbit_;
  ModelScreenLayout layout_;
  Scene scene_;
  bool scene_moving_ = false;
  bool scene_dirty_ = true;
  uint64_t scene_serial_ = 0;
  // The last picture of the 3D view and what it showed.
  cv::Mat view_image_;
  uint64_t drawn_serial_ = 0;
  ViewCamera drawn_view_;
  int drawn_msaa_ = 0;
  size_t points_drawn_ = 0;
  double still_s_ = 1e9;
  // Mouse state across frames.
  bool was_down_[3] = {false, false, false};
  Eigen::Vector2d last_mouse_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d press_at_ = Eigen::Vector2d::Zero();
  bool press_in_viewport_ = false;
  std::vector<Eigen::Vector2d> lasso_px_;  // viewport pixels
  // Plane tool.
  std::vector<Eigen::Vector3d> plane_picks_;
  std::optional<DeletePlaneEdit> plane_;
  float plane_distance_ = 0.0f;  // model units
  bool plane_below_ = true;
  // Box tool.
  DeleteBoxEdit box_;
  Measurement measurement_;
  struct ObjectBox {
    Eigen::Vector3d center = Eigen::Vector3d::Zero();
    Eigen::Matrix3d world_from_frame = Eigen::Matrix3d::Identity();
    Eigen::Vector3d min = Eigen::Vector3d::Zero(), max = Eigen::Vector3d::Zero();  // object frame
    std::string label;
  };
  std::optional<ObjectBox> object_box_;
  // The shots view.
  bool shots_view_ = false;
  std::vector<image_id_t> shot_ids_;  // registered shots, model image order
  int shot_index_ = 0;
  bool shot_loaded_ = false;          // shot_image_ / shot_mask_ / shot_picture_ are the shown shot's
  cv::Mat shot_image_, shot_mask_;
  cv::Mat shot_picture_;              // what is drawn: the image with the mask blended in
  bool shot_uploaded_ = false;        // shot_picture_ is in the texture
  std::string shot_note_;             // why the picture or mask is missing
  std::vector<Stroke> strokes_;
  std::optional<Stroke> drawing_;     // the stroke under the mouse
  int drawing_button_ = -1;
  StrokeLabel pen_label_ = StrokeLabel::kObject;
  double pen_width_px_ = 9.0;
  bool scribbles_unreadable_ = false;  // the file at Open did not parse: kept aside before the first save
  std::string strokes_note_;           // what was wrong with the strokes file at Open
  std::unique_ptr<StepRunner> steps_;
  int steps_seen_ = 0;  // finished steps already reloaded
  std::string step_label_;  // the step running or last run, as the screen names it ("photo hull")
  std::string message_;
};

}  // namespace viewsphere
