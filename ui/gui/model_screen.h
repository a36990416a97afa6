// The model screen (after Finish, or `viewsphere gui --session DIR`): the
// session's sparse cloud, dense cloud, cleaned cloud and mesh with the cameras,
// orbit / pan / zoom and views along the object frame's axes; seed 002's
// cleanup tools by mouse (delete plane from three picked points or the table
// plane, lasso keep / delete, delete box) with undo / redo on a CloudEditor
// whose edit list is the very SESSION/dense/edits.json `viewsphere clean
// --edits` replays; the two-point measure in mm from measure.json's scale;
// and the steps (dense, clean, mesh, measure, export) run as `viewsphere`
// subprocesses with progress and Cancel while the screen stays responsive.
#pragma once

#include <array>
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
  std::shared_ptr<const open3d::geometry::TriangleMesh> mesh;   // mesh/mesh.ply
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
};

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
  std::unique_ptr<StepRunner> steps_;
  int steps_seen_ = 0;  // finished steps already reloaded
  std::string message_;
};

}  // namespace viewsphere
