#include "ui/gui/model_screen.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/durable_file.h"
#include "capture/stats.h"
#include "recon/cloud/cleanup.h"
#include "recon/cloud/ply.h"
#include "recon/cloud/session.h"
#include "recon/measure/measure.h"
#include "recon/sfm/session_model.h"
#include "ui/gui/figures.h"
#include "ui/gui/widgets.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

constexpr double kClickSlopPx = 4.0;  // a press that moves less is a click, not a drag
constexpr float kPanelWidth = 320.0f;
// The shots view's colours: object strokes green, background red; the mask
// tints the object blue and darkens the background.
constexpr ImU32 kObjectStrokeColor = IM_COL32(40, 220, 70, 255);
constexpr ImU32 kBackgroundStrokeColor = IM_COL32(235, 45, 45, 255);
const cv::Scalar kMaskTintBgr(255, 150, 30);
constexpr double kMaskTint = 0.35;       // share of the tint over the object
constexpr double kBackgroundShade = 0.55;  // the background's brightness under a mask

// The object frame the viewer orbits in: the session's volume, else the
// cameras' centroid with world axes.
void FrameOf(const ModelLayers& layers, Eigen::Vector3d* center, Eigen::Matrix3d* world_from_frame, double* radius) {
  if (layers.volume) {
    *center = layers.volume->center;
    *world_from_frame = layers.volume->model_from_object;
    *radius = 0.5 * (layers.volume->box_max - layers.volume->box_min).norm();
    return;
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : layers.model.images) sum += CameraCenter(image.cam_from_world);
  *center = sum / std::max<size_t>(1, layers.model.images.size());
  *world_from_frame = Eigen::Matrix3d::Identity();
  double r = 0.0;
  for (const auto& [id, image] : layers.model.images) r = std::max(r, (CameraCenter(image.cam_from_world) - *center).norm());
  *radius = std::max(0.5 * r, 1e-6);
}

}  // namespace

const char* ModelLayerName(ModelLayer layer) {
  switch (layer) {
    case ModelLayer::kSparse: return "sparse";
    case ModelLayer::kDense: return "dense";
    case ModelLayer::kCleaned: return "cleaned";
    case ModelLayer::kMesh: return "mesh";
  }
  return "?";
}

const char* ModelToolName(ModelTool tool) {
  switch (tool) {
    case ModelTool::kOrbit: return "orbit";
    case ModelTool::kPlane: return "plane";
    case ModelTool::kLassoDelete: return "lasso_delete";
    case ModelTool::kLassoKeep: return "lasso_keep";
    case ModelTool::kBox: return "box";
    case ModelTool::kMeasure: return "measure";
  }
  return "?";
}

Status ModelScreenOptions::Check() const {
  if (moving_points < 0) return Status(StatusCode::kInvalidArgument, "moving_points must be >= 0");
  if (!(still_after_s >= 0.0)) return Status(StatusCode::kInvalidArgument, "still_after_s must be >= 0");
  if (!(pick_radius_px > 0.0)) return Status(StatusCode::kInvalidArgument, "pick_radius_px must be > 0");
  if (!(orbit_deg_per_px > 0.0)) return Status(StatusCode::kInvalidArgument, "orbit_deg_per_px must be > 0");
  if (!(pen_width_px > 0.0 && pen_width_px <= 1000.0))
    return Status(StatusCode::kInvalidArgument, "pen_width_px must be in (0, 1000] (the strokes file's range)");
  if (!(pen_step_px > 0.0)) return Status(StatusCode::kInvalidArgument, "pen_step_px must be > 0");
  return Status::Ok();
}

Eigen::AlignedBox2d FitImageRect(const Eigen::AlignedBox2d& area, cv::Size image_size) {
  VS_CHECK(image_size.width > 0 && image_size.height > 0);
  const double scale = std::min(area.sizes().x() / image_size.width, area.sizes().y() / image_size.height);
  const Eigen::Vector2d half = 0.5 * scale * Eigen::Vector2d(image_size.width, image_size.height);
  return Eigen::AlignedBox2d(area.center() - half, area.center() + half);
}

Eigen::Vector2d ShotPixelFromWindow(const Eigen::AlignedBox2d& rect, cv::Size image_size,
                                    const Eigen::Vector2d& window) {
  const Eigen::Vector2d size(image_size.width, image_size.height);
  return (window - rect.min()).cwiseQuotient(rect.sizes()).cwiseProduct(size);
}

Eigen::Vector2d WindowFromShotPixel(const Eigen::AlignedBox2d& rect, cv::Size image_size,
                                    const Eigen::Vector2d& pixel) {
  const Eigen::Vector2d size(image_size.width, image_size.height);
  return rect.min() + pixel.cwiseQuotient(size).cwiseProduct(rect.sizes());
}

ViewCamera OrbitView::Camera(int width, int height) const {
  ViewCamera camera = ViewCamera::Orbit(target, radius / std::max(zoom, 1e-6), world_from_frame, azimuth_deg,
                                        elevation_deg, width, height);
  return camera;
}

OrbitView DefaultOrbitView(const ModelLayers& layers) {
  OrbitView view;
  FrameOf(layers, &view.target, &view.world_from_frame, &view.radius);
  return view;
}

StatusOr<ModelLayers> LoadModelLayers(const std::string& session_dir) {
  ModelLayers layers;
  layers.session_dir = session_dir;
  SessionModelNeeds needs;
  needs.min_images = 1;
  needs.supported_cameras = false;
  needs.step = "gui";
  StatusOr<SessionModel> loaded = LoadSessionModel(session_dir, needs);
  if (!loaded.ok()) {
    if (loaded.status().code() == StatusCode::kNotFound)
      return Status(StatusCode::kNotFound, session_dir + " has no model to show (" + loaded.status().message() +
                                               "): capture or replay into it first, or give --camera to capture");
    return loaded.status();
  }
  layers.model = std::move(loaded->model);
  layers.volume = loaded->volume;
  layers.image_paths = std::move(loaded->image_paths);
  // Once per load: every replay and edit on the screen uses them.
  StatusOr<SessionMasks> masks = ReadSessionMasks(session_dir, layers.model);
  if (masks.ok()) layers.masks = std::move(*masks);
  else layers.notes.push_back("masks not used: " + masks.status().message());
  const fs::path session(session_dir);
  std::error_code ec;
  const fs::path fused = session / "dense/fused.ply";
  if (fs::is_regular_file(fused, ec)) {
    StatusOr<open3d::geometry::PointCloud> cloud = ReadCloudPly(fused.string());
    if (cloud.ok()) layers.fused = std::make_shared<open3d::geometry::PointCloud>(std::move(*cloud));
    else layers.notes.push_back("dense/fused.ply not shown: " + cloud.status().message());
  }
  // The mesh layer: mesh/mesh.ply, else the hull's surface until `mesh` has run.
  for (const char* rel : {"mesh/mesh.ply", "hull/hull.ply"}) {
    const fs::path mesh = session / rel;
    if (!fs::is_regular_file(mesh, ec)) continue;
    StatusOr<open3d::geometry::TriangleMesh> read = ReadMeshPly(mesh.string());
    if (read.ok()) {
      layers.mesh = std::make_shared<open3d::geometry::TriangleMesh>(std::move(*read));
      layers.mesh_source = rel;
      break;
    }
    layers.notes.push_back(std::string(rel) + " not shown: " + read.status().message());
  }
  StatusOr<std::optional<ScaleEstimate>> scale = ReadMeasuredScale(session_dir);
  if (scale.ok()) layers.scale = *scale;
  else layers.notes.push_back("measure.json not used: " + scale.status().message());
  if (layers.scale) {
    std::ifstream in(session / "measure.json");
    try {
      nlohmann::json j;
      in >> j;
      const nlohmann::json dims = j.value("dimensions_mm", nlohmann::json());
      if (dims.is_object() && dims.value("width", nlohmann::json()).is_number())
        layers.dimensions_mm = Eigen::Vector3d(dims["width"].get<double>(), dims["depth"].get<double>(),
                                               dims["height"].get<double>());
    } catch (const std::exception& e) {
      layers.notes.push_back(std::string("measure.json dimensions not read: ") + e.what());
    }
  }
  for (const char* list : {"dense/edits.json", "dense/clean_edits.json"}) {
    if (fs::is_regular_file(session / list, ec)) {
      layers.edits_source = (session / list).string();
      break;
    }
  }
  return layers;
}

ModelScreen::ModelScreen(ModelScreenOptions options, ImGuiLayer* layer, SceneRenderer* renderer)
    : options_(std::move(options)), imgui_(layer), renderer_(renderer) {
  steps_ = std::make_unique<StepRunner>(options_.viewsphere_binary);
  pen_width_px_ = options_.pen_width_px;
}

ModelScreen::~ModelScreen() = default;

StatusOr<std::unique_ptr<ModelScreen>> ModelScreen::Open(const std::string& session_dir,
                                                         const ModelScreenOptions& options, ImGuiLayer* layer,
                                                         SceneRenderer* renderer) {
  VS_RETURN_IF_ERROR(options.Check());
  VS_CHECK(layer != nullptr && renderer != nullptr);
  std::unique_ptr<ModelScreen> screen(new ModelScreen(options, layer, renderer));
  StatusOr<ModelLayers> layers = LoadModelLayers(session_dir);
  VS_RETURN_IF_ERROR(layers.status());
  screen->layers_ = std::move(*layers);
  VS_RETURN_IF_ERROR(screen->Reload());
  screen->orbit_ = DefaultOrbitView(screen->layers_);
  screen->layer_ = screen->layers_.fused ? ModelLayer::kCleaned : ModelLayer::kSparse;
  screen->LoadStrokes();
  return screen;
}

// Rebuilds what the files hold: sparse points, the editor over fused.ply with
// the session's edit list replayed, the mesh's vertices, the tools' defaults.
Status ModelScreen::Reload() {
  sparse_points_.clear();
  sparse_colors_.clear();
  for (const auto& [id, point] : layers_.model.points3D) {
    sparse_points_.push_back(point.xyz);
    sparse_colors_.emplace_back(point.rgb[0] / 255.0f, point.rgb[1] / 255.0f, point.rgb[2] / 255.0f);
  }
  editor_.reset();
  cleaned_points_.clear();
  if (layers_.fused) {
    editor_ = std::make_unique<CloudEditor>(layers_.fused);
    if (!layers_.edits_source.empty()) {
      StatusOr<std::vector<CloudEdit>> edits = ReadEditList(layers_.edits_source);
      if (!edits.ok()) {
        layers_.notes.push_back("edit list not replayed: " + edits.status().message());
      } else {
        EditContext context;
        context.model = &layers_.model;
        context.volume = layers_.volume ? &*layers_.volume : nullptr;
        context.masks = layers_.masks.empty() ? nullptr : &layers_.masks;
        for (const CloudEdit& edit : *edits) {
          StatusOr<size_t> applied = editor_->Apply(edit, context);
          if (!applied.ok()) {
            layers_.notes.push_back(layers_.edits_source + ": " + EditName(edit) +
                                    " not replayed: " + applied.status().message());
            break;
          }
        }
      }
    }
    RefreshCleanedPoints();
  }
  mesh_points_.clear();
  if (layers_.mesh) mesh_points_ = layers_.mesh->vertices_;

  Eigen::Vector3d center;
  Eigen::Matrix3d world_from_frame;
  double radius = 1.0;
  FrameOf(layers_, &center, &world_from_frame, &radius);
  box_ = DeleteBoxEdit();
  box_.center = center;
  box_.rotation = Eigen::Quaterniond(world_from_frame);
  box_.half_size = Eigen::Vector3d::Constant(0.25 * radius);
  plane_distance_ = static_cast<float>(0.02 * radius);
  plane_.reset();
  plane_picks_.clear();
  measurement_ = Measurement();
  scene_dirty_ = true;
  // The shots (their masks may be new): read again when next shown.
  shot_ids_.clear();
  for (const auto& [id, image] : layers_.model.images) shot_ids_.push_back(id);
  shot_index_ = std::clamp(shot_index_, 0, std::max(0, static_cast<int>(shot_ids_.size()) - 1));
  shot_loaded_ = false;
  return Status::Ok();
}

void ModelScreen::RefreshCleanedPoints() {
  cleaned_points_.clear();
  if (!editor_) return;
  for (size_t i : editor_->KeptIndices()) cleaned_points_.push_back(layers_.fused->points_[i]);
}

const std::vector<Eigen::Vector3d>& ModelScreen::LayerPoints() const {
  switch (layer_) {
    case ModelLayer::kSparse: return sparse_points_;
    case ModelLayer::kDense: return layers_.fused ? layers_.fused->points_ : sparse_points_;
    case ModelLayer::kCleaned: return editor_ ? cleaned_points_ : sparse_points_;
    case ModelLayer::kMesh: return layers_.mesh ? mesh_points_ : sparse_points_;
  }
  return sparse_points_;
}

// The extents of the shown cloud in the object frame (1-99 % per axis, so a
// stray point does not stretch it), labelled in mm with measure's scale.
void ModelScreen::UpdateObjectBox() {
  object_box_.reset();
  const std::vector<Eigen::Vector3d>& points = LayerPoints();
  if (points.size() < 20 || layer_ == ModelLayer::kSparse) return;
  ObjectBox box;
  double radius = 1.0;
  FrameOf(layers_, &box.center, &box.world_from_frame, &radius);
  std::vector<double> axis[3];
  const size_t stride = std::max<size_t>(1, points.size() / 200000);
  for (size_t i = 0; i < points.size(); i += stride) {
    const Eigen::Vector3d local = box.world_from_frame.transpose() * (points[i] - box.center);
    for (int k = 0; k < 3; ++k) axis[k].push_back(local[k]);
  }
  for (int k = 0; k < 3; ++k) {
    box.min[k] = Quantile(axis[k], 0.01);
    box.max[k] = Quantile(axis[k], 0.99);
  }
  const Eigen::Vector3d size = box.max - box.min;
  if (layers_.scale) {
    const Eigen::Vector3d mm = size * layers_.scale->m_per_unit * 1000.0;
    box.label = "cloud box " + Fixed(mm.x(), 0) + " x " + Fixed(mm.y(), 0) + " x " + Fixed(mm.z(), 0) + " mm";
  } else {
    box.label = "cloud box " + Fixed(size.x(), 3) + " x " + Fixed(size.y(), 3) + " x " + Fixed(size.z(), 3) +
                " units (no scale)";
  }
  object_box_ = box;
}

void ModelScreen::RebuildScene(bool moving) {
  scene_ = Scene();
  Eigen::Vector3d center;
  Eigen::Matrix3d world_from_frame;
  double radius = 1.0;
  FrameOf(layers_, &center, &world_from_frame, &radius);
  if (layer_ == ModelLayer::kMesh && layers_.mesh) {
    scene_ = MeshScene(*layers_.mesh);
    points_drawn_ = layers_.mesh->vertices_.size();
  } else {
    const std::vector<Eigen::Vector3d>& points = LayerPoints();
    // Colours: the sparse model's, the dense cloud's, else grey.
    const bool dense = (layer_ == ModelLayer::kDense || layer_ == ModelLayer::kCleaned) && layers_.fused;
    std::vector<size_t> cleaned_index;
    if (layer_ == ModelLayer::kCleaned && editor_) cleaned_index = editor_->KeptIndices();
    const size_t n = points.size();
    const size_t budget = moving && options_.moving_points > 0 ? static_cast<size_t>(options_.moving_points) : n;
    const size_t stride = std::max<size_t>(1, (n + budget - 1) / std::max<size_t>(1, budget));
    scene_.point_positions.reserve(n / stride + 1);
    scene_.point_colors.reserve(n / stride + 1);
    for (size_t i = 0; i < n; i += stride) {
      scene_.point_positions.push_back(points[i].cast<float>());
      Eigen::Vector3f color(0.55f, 0.55f, 0.6f);
      if (dense) {
        const size_t source = layer_ == ModelLayer::kCleaned ? cleaned_index[i] : i;
        if (layers_.fused->HasColors()) color = layers_.fused->colors_[source].cast<float>();
      } else if (layer_ == ModelLayer::kSparse) {
        color = sparse_colors_[i];
      }
      scene_.point_colors.push_back(color);
    }
    points_drawn_ = scene_.point_positions.size();
    scene_.point_size_px = layer_ == ModelLayer::kSparse ? 3.0f : 2.0f;
  }
  if (show_cameras_) {
    for (const auto& [id, image] : layers_.model.images) {
      const auto camera = layers_.model.cameras.find(image.camera_id);
      double aspect = 4.0 / 3.0, focal = 1.0;
      if (camera != layers_.model.cameras.end() && camera->second.intrinsics.height > 0) {
        aspect = static_cast<double>(camera->second.intrinsics.width) / camera->second.intrinsics.height;
        if (!camera->second.intrinsics.params.empty())
          focal = camera->second.intrinsics.params[0] / camera->second.intrinsics.height;
      }
      scene_.AddFrustum(image.cam_from_world, 0.12 * radius, aspect, focal, Eigen::Vector3f(0.1f, 0.6f, 0.2f));
    }
  }
  // The object frame's axes at its centre (x red, y green, z blue).
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::Vector3f color = Eigen::Vector3f::Zero();
    color[axis] = 0.9f;
    scene_.AddLine(center, center + 0.3 * radius * world_from_frame.col(axis), color);
  }
  if (scene_dirty_) UpdateObjectBox();
  scene_.cache_key = ++scene_serial_;
  scene_moving_ = moving;
  scene_dirty_ = false;
}

std::optional<Eigen::Vector3d> ModelScreen::Pick(const Eigen::Vector2d& pixel) const {
  const ViewCamera& view = layout_.view;
  const Rigid3d cam_from_world = view.CamFromWorld();
  const double f = view.FocalPx();
  const double r2 = options_.pick_radius_px * options_.pick_radius_px;
  struct Candidate {
    double depth, d2;
    size_t index;
  };
  std::vector<Candidate> near;
  const std::vector<Eigen::Vector3d>& points = LayerPoints();
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d x = cam_from_world * points[i];
    if (x.z() <= 1e-9) continue;
    const Eigen::Vector2d p(f * x.x() / x.z() + 0.5 * view.width, f * x.y() / x.z() + 0.5 * view.height);
    const double d2 = (p - pixel).squaredNorm();
    if (d2 <= r2) near.push_back({x.z(), d2, i});
  }
  if (near.empty()) return std::nullopt;
  // What is drawn under the cursor: the points nearest to it in the image
  // (within a pixel or two of the nearest), the front-most of those, and of
  // the ones within a sliver of its depth the one nearest to the cursor.
  double d2_min = near.front().d2;
  for (const Candidate& c : near) d2_min = std::min(d2_min, c.d2);
  const double ring = std::pow(std::sqrt(d2_min) + 2.0, 2);
  double front = std::numeric_limits<double>::infinity();
  for (const Candidate& c : near)
    if (c.d2 <= ring) front = std::min(front, c.depth);
  Eigen::Vector3d center;
  Eigen::Matrix3d world_from_frame;
  double radius = 1.0;
  FrameOf(layers_, &center, &world_from_frame, &radius);
  const double sliver = 0.01 * radius;
  const Candidate* best = nullptr;
  for (const Candidate& c : near)
    if (c.d2 <= ring && c.depth <= front + sliver && (!best || c.d2 < best->d2)) best = &c;
  return points[best->index];
}

// What went wrong is said on the screen (message_): the person sees it there.
void ModelScreen::ApplyEdit(const CloudEdit& edit) {
  if (!editor_) {
    message_ = "no dense cloud to edit: run Dense first";
    return;
  }
  EditContext context;
  context.model = &layers_.model;
  context.volume = layers_.volume ? &*layers_.volume : nullptr;
  context.masks = layers_.masks.empty() ? nullptr : &layers_.masks;
  StatusOr<size_t> removed = editor_->Apply(edit, context);
  if (!removed.ok()) {
    message_ = EditName(edit) + " failed: " + removed.status().message();
    return;
  }
  RefreshCleanedPoints();
  message_ = EditName(edit) + " removed " + std::to_string(*removed) + " points; " +
             std::to_string(editor_->num_points()) + " left";
  layer_ = ModelLayer::kCleaned;
  scene_dirty_ = true;
}

DeletePlaneEdit ModelScreen::TablePlane() const {
  DeletePlaneEdit edit;
  edit.distance = plane_distance_;
  edit.below = plane_below_;
  if (editor_)
    for (auto it = editor_->applied().rbegin(); it != editor_->applied().rend(); ++it)
      if (it->support_plane) {
        edit.plane = *it->support_plane;
        return edit;
      }
  if (layers_.volume && std::isfinite(layers_.volume->support_z)) {
    const Eigen::Vector3d n = layers_.volume->model_from_object.col(2);
    const Eigen::Vector3d on_plane = layers_.volume->center + layers_.volume->support_z * n;
    edit.plane << n, -n.dot(on_plane);
    return edit;
  }
  edit.plane = Eigen::Vector4d::Zero();
  return edit;
}

Status ModelScreen::SaveEdits() {
  if (!editor_) return Status(StatusCode::kFailedPrecondition, "no dense cloud to edit: run Dense first");
  const std::string path = (fs::path(layers_.session_dir) / "dense/edits.json").string();
  VS_RETURN_IF_ERROR(WriteEditList(path, editor_->Edits()));
  layers_.edits_source = path;
  return Status::Ok();
}

void ModelScreen::StartStep(const std::string& step) {
  std::vector<std::string> args = {step, layers_.session_dir};
  if (step == "hull" || step == "photo-hull") {
    // The photo hull carves the visual hull further by photo-consistency; with
    // a dense cloud, plausible points fill its holes (dense/filled.ply).
    args = {"hull", layers_.session_dir};
    if (step == "photo-hull") args.push_back("--photo");
    if (layers_.fused) args.push_back("--fill");
  } else if (step == "clean") {
    // The editor's list, with the automatic cleanup when nothing was edited by
    // hand: after the masks' background when there are masks, as the CLI does.
    if (editor_ && editor_->Edits().empty()) {
      const std::string path = (fs::path(layers_.session_dir) / "dense/edits.json").string();
      std::vector<CloudEdit> automatic;
      if (!layers_.masks.empty()) automatic.push_back(MaskEdit());
      automatic.push_back(AutomaticEdit());
      if (Status written = WriteEditList(path, automatic); !written.ok()) {
        message_ = written.message();
        return;
      }
      layers_.edits_source = path;
    } else if (Status saved = SaveEdits(); !saved.ok()) {
      message_ = saved.message();
      return;
    }
    args.push_back("--edits");
    args.push_back(layers_.edits_source);
  } else if (step == "export") {
    args.push_back("--format");
    args.push_back("ply");
  } else if (step == "segment-strokes") {
    if (strokes_.empty()) {
      message_ = "no strokes yet: in the shots view (5) drag over the object (left) and the background (right)";
      return;
    }
    if (Status saved = SaveStrokes(); !saved.ok()) {
      message_ = saved.message();
      return;
    }
    args = {"segment", layers_.session_dir, "--scribbles", ScribblesPath()};
  }
  const Status started = steps_->Start(args);
  if (!started.ok()) {
    message_ = started.message();
    return;
  }
  // Both hulls run `hull`: the screen names the one asked for.
  step_label_ = step == "photo-hull" ? "photo hull" : args.front();
  message_ = step_label_ + (args.size() > 2 && args[2] == "--scribbles" ? " with strokes" : "") + " started";
}

void ModelScreen::OnStepFinished() {
  const StepProgress progress = steps_->progress();
  const Status outcome = progress.outcome.value_or(Status::Ok());
  const std::string name = step_label_.empty() ? progress.step : step_label_;
  message_ = name + (outcome.ok() ? " done in " + Fixed(progress.elapsed_s, 1) + " s"
                                  : " did not finish: " + outcome.message());
  if (!outcome.ok()) {
    // The child names the missing mask; the screen says which button makes them.
    if (progress.step == "hull" && outcome.message().find("/masks/") != std::string::npos &&
        outcome.message().find(" is missing") != std::string::npos)
      message_ += "; run Segment (or Segment with strokes) first: it writes SESSION/masks";
    return;
  }
  // What the step wrote replaces what is shown; the tools keep their place.
  const ModelLayer shown = layer_;
  const OrbitView view = orbit_;
  StatusOr<ModelLayers> layers = LoadModelLayers(layers_.session_dir);
  if (!layers.ok()) {
    message_ += "; reloading failed: " + layers.status().message();
    return;
  }
  layers_ = std::move(*layers);
  if (Status reloaded = Reload(); !reloaded.ok()) message_ += "; " + reloaded.message();
  orbit_ = view;
  layer_ = shown;
  if (progress.step == "dense") layer_ = ModelLayer::kDense;
  if ((progress.step == "mesh" || progress.step == "hull") && layers_.mesh) {
    layer_ = ModelLayer::kMesh;
    message_ += "; the mesh layer shows " + layers_.mesh_source + " (" + std::to_string(layers_.mesh->vertices_.size()) +
                " vertices)";
  }
}

void ModelScreen::HandleViewport(const GuiInput& input, const Eigen::AlignedBox2d& viewport) {
  const Eigen::Vector2d mouse(input.mouse_x, input.mouse_y);
  const Eigen::Vector2d local = mouse - viewport.min();
  const bool inside = viewport.contains(mouse);
  bool moved_view = false;
  for (int b = 0; b < 3; ++b) {
    const bool down = input.mouse_down[b];
    const bool pressed = down && !was_down_[b];
    const bool released = !down && was_down_[b];
    if (pressed && b == 0) {
      press_at_ = mouse;
      press_in_viewport_ = inside;  // the panel lies beside the viewport, never over it
      if (press_in_viewport_ && (tool_ == ModelTool::kLassoDelete || tool_ == ModelTool::kLassoKeep))
        lasso_px_ = {local};
    }
    const Eigen::Vector2d delta = mouse - last_mouse_;
    const bool dragging = down && (mouse - press_at_).norm() > kClickSlopPx;
    if (b == 0 && down && press_in_viewport_) {
      if (tool_ == ModelTool::kLassoDelete || tool_ == ModelTool::kLassoKeep) {
        if (lasso_px_.empty() || (local - lasso_px_.back()).norm() >= 2.0) lasso_px_.push_back(local);
      } else if (tool_ == ModelTool::kBox && dragging) {
        // Move the box in the view plane at its own depth.
        const Rigid3d cam_from_world = layout_.view.CamFromWorld();
        const double depth = std::max((cam_from_world * box_.center).z(), 1e-6);
        const Eigen::Matrix3d world_from_cam = cam_from_world.rotation.toRotationMatrix().transpose();
        box_.center += world_from_cam * Eigen::Vector3d(delta.x(), delta.y(), 0.0) * depth / layout_.view.FocalPx();
      } else if (dragging && delta.squaredNorm() > 0.0) {
        orbit_.azimuth_deg -= options_.orbit_deg_per_px * delta.x();
        orbit_.elevation_deg = std::clamp(orbit_.elevation_deg + options_.orbit_deg_per_px * delta.y(), -89.0, 89.0);
        moved_view = true;
      }
    }
    if ((b == 1 || b == 2) && down && inside && delta.squaredNorm() > 0.0 && was_down_[b]) {
      // Pan: the target follows the drag in the view plane.
      const ViewCamera camera = layout_.view;
      const Eigen::Matrix3d world_from_cam = camera.CamFromWorld().rotation.toRotationMatrix().transpose();
      const double depth = (camera.eye - camera.target).norm();
      orbit_.target -= world_from_cam * Eigen::Vector3d(delta.x(), delta.y(), 0.0) * depth / camera.FocalPx();
      moved_view = true;
    }
    if (released && b == 0 && press_in_viewport_) {
      const bool click = (mouse - press_at_).norm() <= kClickSlopPx;
      if ((tool_ == ModelTool::kLassoDelete || tool_ == ModelTool::kLassoKeep) && lasso_px_.size() >= 3) {
        PolygonEdit edit;
        edit.keep_inside = tool_ == ModelTool::kLassoKeep;
        const ViewCamera& view = layout_.view;
        edit.view = PolygonView{view.CamFromWorld(), view.FocalPx(), Eigen::Vector2d(0.5 * view.width, 0.5 * view.height)};
        edit.polygon_px = lasso_px_;
        ApplyEdit(edit);
        lasso_px_.clear();
      } else if (click && (tool_ == ModelTool::kPlane || tool_ == ModelTool::kMeasure)) {
        const std::optional<Eigen::Vector3d> picked = Pick(local);
        if (!picked) {
          message_ = "no point under the cursor: click on the cloud";
        } else if (tool_ == ModelTool::kPlane) {
          if (plane_picks_.size() >= 3) plane_picks_.clear();
          plane_picks_.push_back(*picked);
          plane_.reset();
          if (plane_picks_.size() == 3) {
            Eigen::Vector3d n = (plane_picks_[1] - plane_picks_[0]).cross(plane_picks_[2] - plane_picks_[0]);
            if (n.norm() < 1e-12) {
              message_ = "the three points are on a line: pick again";
              plane_picks_.clear();
            } else {
              n.normalize();
              DeletePlaneEdit edit;
              edit.plane << n, -n.dot(plane_picks_[0]);
              // The normal points toward the object: "below" is the side away from it.
              Eigen::Vector3d center;
              Eigen::Matrix3d world_from_frame;
              double radius = 1.0;
              FrameOf(layers_, &center, &world_from_frame, &radius);
              // Three clicks are a seed, not the surface: their noise tilts the
              // plane, which a large table turns into centimetres at its edge.
              StatusOr<Eigen::Vector4d> snapped =
                  SnapPlaneToCloud(LayerPoints(), edit.plane, std::max(3.0 * plane_distance_, 0.03 * radius),
                                   std::max(0.25 * plane_distance_, 1e-6 * radius),
                                   layers_.volume ? &*layers_.volume : nullptr);
              if (snapped.ok()) edit.plane = *snapped;
              if (edit.plane.head<3>().dot(center) + edit.plane[3] < 0.0) edit.plane = -edit.plane;
              plane_ = edit;
              message_ = "plane fitted to the surface at the three points: Apply (Enter) removes it";
            }
          } else {
            message_ = "plane: point " + std::to_string(plane_picks_.size()) + " of 3";
          }
        } else {
          if (measurement_.picks.size() >= 2) measurement_ = Measurement();
          measurement_.picks.push_back(*picked);
          if (measurement_.picks.size() == 2) {
            measurement_.distance_units = (measurement_.picks[1] - measurement_.picks[0]).norm();
            if (layers_.scale) {
              measurement_.distance_mm = measurement_.distance_units * layers_.scale->m_per_unit * 1000.0;
              measurement_.sigma_mm = *measurement_.distance_mm * layers_.scale->relative_sigma;
            }
          }
        }
      }
    }
    was_down_[b] = down;
  }
  if (inside && input.wheel != 0.0f) {
    orbit_.zoom = std::clamp(orbit_.zoom * std::pow(1.15, input.wheel), 0.05, 200.0);
    moved_view = true;
  }
  last_mouse_ = mouse;
  still_s_ = moved_view ? 0.0 : still_s_ + input.dt_s;
}

void ModelScreen::DrawOverlays(const Eigen::AlignedBox2d& viewport) {
  ImDrawList* draw = ImGui::GetWindowDrawList();
  const ViewCamera& view = layout_.view;
  auto to_screen = [&](const Eigen::Vector3d& x) -> std::optional<Eigen::Vector2d> {
    std::optional<Eigen::Vector2d> p = view.Project(x);
    if (p) *p += viewport.min();
    return p;
  };
  auto segment = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, ImU32 color, float width) {
    const auto pa = to_screen(a), pb = to_screen(b);
    if (pa && pb) draw->AddLine(ToIm(*pa), ToIm(*pb), color, width);
  };
  if (tool_ == ModelTool::kBox) {
    const Eigen::Matrix3d r = box_.rotation.normalized().toRotationMatrix();
    auto corner = [&](int i) {
      const Eigen::Vector3d s((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
      return Eigen::Vector3d(box_.center + r * s.cwiseProduct(box_.half_size));
    };
    for (int i = 0; i < 8; ++i)
      for (int bit : {1, 2, 4})
        if (!(i & bit)) segment(corner(i), corner(i | bit), IM_COL32(255, 120, 0, 255), 2.5f);
  }
  if (!lasso_px_.empty()) {
    for (size_t i = 1; i < lasso_px_.size(); ++i)
      draw->AddLine(ToIm(lasso_px_[i - 1] + viewport.min()), ToIm(lasso_px_[i] + viewport.min()),
                    IM_COL32(255, 40, 200, 255), 2.0f);
  }
  for (const Eigen::Vector3d& p : plane_picks_)
    if (auto s = to_screen(p)) draw->AddCircleFilled(ToIm(*s), 5.0f, IM_COL32(0, 160, 255, 255));
  for (const Eigen::Vector3d& p : measurement_.picks)
    if (auto s = to_screen(p)) draw->AddCircleFilled(ToIm(*s), 5.0f, IM_COL32(255, 220, 0, 255));
  if (measurement_.picks.size() == 2) {
    segment(measurement_.picks[0], measurement_.picks[1], IM_COL32(255, 220, 0, 255), 2.0f);
    const auto mid = to_screen(0.5 * (measurement_.picks[0] + measurement_.picks[1]));
    const std::string text = measurement_.distance_mm
                                 ? Fixed(*measurement_.distance_mm, 1) + " mm ± " + Fixed(measurement_.sigma_mm, 1)
                                 : Fixed(measurement_.distance_units, 4) + " units (no scale)";
    if (mid) draw->AddText(ToIm(*mid + Eigen::Vector2d(8, -16)), IM_COL32(255, 220, 0, 255), text.c_str());
  }
  // The object's width x depth x height box (object frame) with its size.
  if (object_box_) {
    const ObjectBox& box = *object_box_;
    auto corner = [&](int i) {
      const Eigen::Vector3d local((i & 1) ? box.max.x() : box.min.x(), (i & 2) ? box.max.y() : box.min.y(),
                                  (i & 4) ? box.max.z() : box.min.z());
      return Eigen::Vector3d(box.center + box.world_from_frame * local);
    };
    for (int i = 0; i < 8; ++i)
      for (int bit : {1, 2, 4})
        if (!(i & bit)) segment(corner(i), corner(i | bit), IM_COL32(90, 200, 255, 200), 1.5f);
    if (const auto top = to_screen(corner(7)))
      draw->AddText(ToIm(*top + Eigen::Vector2d(6, -18)), IM_COL32(90, 200, 255, 255), box.label.c_str());
  }
}

bool ModelScreen::PanelButton(const std::string& label, bool enabled, bool half) {
  // Half of the panel's content width, wherever the cursor is on the row.
  const float content = ImGui::GetWindowContentRegionMax().x - ImGui::GetWindowContentRegionMin().x;
  const float width = half ? 0.5f * (content - ImGui::GetStyle().ItemSpacing.x) : -1.0f;
  if (!enabled) ImGui::BeginDisabled();
  const bool pressed = ImGui::Button(label.c_str(), ImVec2(width, 0.0f));
  if (!enabled) ImGui::EndDisabled();
  layout_.buttons.emplace_back(label, LastItemBox());
  return pressed && enabled;
}

void ModelScreen::DrawPanel(const GuiInput& input, bool* quit) {
  layout_.buttons.clear();
  auto button = [this](const std::string& label, bool enabled = true) { return PanelButton(label, enabled); };
  const bool busy = steps_->running();
  ImGui::Text("session %s", fs::path(layers_.session_dir).filename().c_str());
  ImGui::Separator();
  ImGui::Text("show");
  const struct {
    ModelLayer layer;
    const char* label;
    bool available;
  } layers[] = {{ModelLayer::kSparse, "1 sparse", true},
                {ModelLayer::kDense, "2 dense", layers_.fused != nullptr},
                {ModelLayer::kCleaned, "3 cleaned", editor_ != nullptr},
                {ModelLayer::kMesh, "4 mesh", layers_.mesh != nullptr}};
  for (size_t i = 0; i < std::size(layers); ++i) {
    const auto& l = layers[i];
    if (!l.available) ImGui::BeginDisabled();
    if (ImGui::RadioButton(l.label, !shots_view_ && layer_ == l.layer)) {
      layer_ = l.layer;
      shots_view_ = false;
      scene_dirty_ = true;
    }
    layout_.buttons.emplace_back(l.label, LastItemBox());
    if (!l.available) ImGui::EndDisabled();
    if (i % 2 == 0) ImGui::SameLine(140.0f);  // two to a row: the panel is narrow
  }
  if (shot_ids_.empty()) ImGui::BeginDisabled();
  if (ImGui::RadioButton("5 shots", shots_view_)) shots_view_ = true;
  layout_.buttons.emplace_back("5 shots", LastItemBox());
  if (shot_ids_.empty()) ImGui::EndDisabled();
  if (ImGui::Checkbox("cameras [c]", &show_cameras_)) scene_dirty_ = true;
  ImGui::Text("view along");
  ImGui::SameLine();
  for (const auto& [label, az, el] : {std::tuple<const char*, double, double>{"x", 0.0, 0.0},
                                      std::tuple<const char*, double, double>{"y", 90.0, 0.0},
                                      std::tuple<const char*, double, double>{"z", -90.0, 89.0}}) {
    if (ImGui::SmallButton(label)) {
      orbit_.azimuth_deg = az;
      orbit_.elevation_deg = el;
    }
    layout_.buttons.emplace_back(std::string("view ") + label, LastItemBox());
    ImGui::SameLine();
  }
  ImGui::NewLine();
  ImGui::Separator();
  if (shots_view_) {
    DrawShotsPanel();
  } else {
    ImGui::Text("tool: %s", ModelToolName(tool_));
    const struct {
      ModelTool tool;
      const char* label;
    } tools[] = {{ModelTool::kOrbit, "Orbit [o]"},        {ModelTool::kPlane, "Delete plane [p]"},
                 {ModelTool::kLassoDelete, "Lasso delete [l]"}, {ModelTool::kLassoKeep, "Lasso keep [k]"},
                 {ModelTool::kBox, "Delete box [b]"},     {ModelTool::kMeasure, "Measure [m]"}};
    for (const auto& t : tools)
      if (button(t.label)) tool_ = t.tool;
    bool apply = input.keys.find('\r') != std::string::npos || input.keys.find('\n') != std::string::npos;
    if (tool_ == ModelTool::kPlane) {
      ImGui::DragFloat("distance", &plane_distance_, 0.001f * std::max(1e-6f, plane_distance_ * 50.0f), 0.0f, 1e6f,
                       "%.4f");
      ImGui::Checkbox("and everything below", &plane_below_);
      if (button("Table plane [t]") || input.keys.find('t') != std::string::npos) {
        DeletePlaneEdit table = TablePlane();
        if (table.plane.head<3>().norm() < 1e-12) message_ = "no table plane known: pick three points on it";
        else {
          plane_ = table;
          plane_picks_.clear();
          message_ = "the table plane: Apply (Enter) removes it";
        }
      }
      if (plane_) {
        plane_->distance = plane_distance_;
        plane_->below = plane_below_;
      }
      apply |= button("Apply [Enter]", plane_.has_value());
      if (apply && plane_) {
        ApplyEdit(*plane_);
        plane_.reset();
        plane_picks_.clear();
      }
    } else if (tool_ == ModelTool::kBox) {
      Eigen::Vector3f half = box_.half_size.cast<float>();
      if (ImGui::DragFloat3("half size", half.data(), 0.002f * half.maxCoeff(), 1e-6f, 1e6f, "%.4f"))
        box_.half_size = half.cast<double>().cwiseMax(1e-9);
      if (input.keys.find('+') != std::string::npos) box_.half_size *= 1.15;
      if (input.keys.find('-') != std::string::npos) box_.half_size /= 1.15;
      ImGui::TextWrapped("drag the box with the mouse; + / - size it");
      apply |= button("Delete box [Enter]");
      if (apply) ApplyEdit(box_);
    } else if (tool_ == ModelTool::kMeasure) {
      ImGui::TextWrapped("click two points on the surface");
      if (measurement_.picks.size() == 2) {
        if (measurement_.distance_mm)
          ImGui::Text("%.1f mm ± %.1f (%s)", *measurement_.distance_mm, measurement_.sigma_mm,
                      layers_.scale->source.c_str());
        else
          ImGui::TextWrapped("%.4f model units: run Measure for a scale", measurement_.distance_units);
      }
    } else if (tool_ == ModelTool::kLassoDelete || tool_ == ModelTool::kLassoKeep) {
      ImGui::TextWrapped(tool_ == ModelTool::kLassoKeep ? "draw around what to keep"
                                                        : "draw around what to delete");
    }
    const bool can_undo = editor_ && editor_->CanUndo(), can_redo = editor_ && editor_->CanRedo();
    ImGui::BeginGroup();
    bool undo = button("Undo [z]", can_undo) || (can_undo && input.keys.find('z') != std::string::npos);
    bool redo = button("Redo [y]", can_redo) || (can_redo && input.keys.find('y') != std::string::npos);
    ImGui::EndGroup();
    if ((undo && editor_->Undo()) || (redo && editor_->Redo())) {
      RefreshCleanedPoints();
      message_ = std::string(undo ? "undone" : "redone") + "; " + std::to_string(editor_->num_points()) + " points";
      scene_dirty_ = true;
    }
  }
  if (editor_) ImGui::Text("cloud: %zu of %zu points, %zu edits", editor_->num_points(), editor_->num_input_points(),
                           editor_->applied().size());
  if (layers_.dimensions_mm)
    ImGui::TextWrapped("measured %.0f x %.0f x %.0f mm (w x d x h; measure.json: footprint-aligned, height from "
                       "the table)",
                       layers_.dimensions_mm->x(), layers_.dimensions_mm->y(), layers_.dimensions_mm->z());
  ImGui::Separator();
  ImGui::Text("steps");
  // Without texture: masks, then the shape from the silhouettes (docs/segment.md, docs/hull.md).
  if (button("Segment", !busy)) StartStep("segment");
  // The strokes of the shots view (Enter there); every shot's mask changes.
  if (button("Segment with strokes", !busy && !strokes_.empty()) ||
      (shots_view_ && !busy && !strokes_.empty() &&
       (input.keys.find('\r') != std::string::npos || input.keys.find('\n') != std::string::npos)))
    StartStep("segment-strokes");
  // Two to a row where the labels are short.
  if (PanelButton("Hull", !busy, true)) StartStep("hull");
  ImGui::SameLine();
  if (PanelButton("Photo hull", !busy, true)) StartStep("photo-hull");
  if (PanelButton("Dense", !busy, true)) StartStep("dense");
  ImGui::SameLine();
  if (PanelButton("Mesh", !busy, true)) StartStep("mesh");
  if (button("Save edits + Clean [s]", !busy && editor_ != nullptr) ||
      (!busy && editor_ && input.keys.find('s') != std::string::npos))
    StartStep("clean");
  if (PanelButton("Measure", !busy, true)) StartStep("measure");
  ImGui::SameLine();
  if (PanelButton("Export PLY", !busy, true)) StartStep("export");
  const StepProgress progress = steps_->progress();
  if (progress.running) {
    ImGui::Text("%s: %.0f s", progress.step.c_str(), progress.elapsed_s);
    // Without a fraction the bar sweeps, so the person sees it is alive.
    const float fraction = progress.fraction ? static_cast<float>(*progress.fraction)
                                             : static_cast<float>(std::fmod(progress.elapsed_s / 3.0, 1.0));
    ImGui::ProgressBar(fraction, ImVec2(-1.0f, 0.0f), progress.fraction ? nullptr : "working");
    ImGui::TextWrapped("%s", progress.last_line.c_str());
    if (button("Cancel")) steps_->Cancel();
  }
  ImGui::Separator();
  ImGui::PushTextWrapPos(0.0f);
  if (!message_.empty()) ImGui::TextWrapped("%s", message_.c_str());
  for (const std::string& note : layers_.notes) ImGui::TextWrapped("note: %s", note.c_str());
  ImGui::PopTextWrapPos();
  if (input.keys.find('q') != std::string::npos) *quit = true;
}

StatusOr<ModelScreen::Frame> ModelScreen::Draw(const GuiInput& input, int width, int height) {
  Frame out;
  // A finished step: show what it wrote.
  if (const StepProgress progress = steps_->progress(); !progress.running && progress.finished != steps_seen_) {
    steps_seen_ = progress.finished;
    OnStepFinished();
  }
  for (char c : input.keys) {
    if (c == '5' && !shot_ids_.empty()) {
      shots_view_ = !shots_view_;
      continue;
    }
    if (shots_view_) {
      // The shots view's keys; a layer's key leaves it for that layer.
      switch (c) {
        case '[': ShowShot(shot_index_ - 1); break;
        case ']': ShowShot(shot_index_ + 1); break;
        case 'o': pen_label_ = StrokeLabel::kObject; break;
        case 'g': pen_label_ = StrokeLabel::kBackground; break;
        case '+': pen_width_px_ = std::min(1000.0, pen_width_px_ + options_.pen_step_px); break;
        case '-': pen_width_px_ = std::max(1.0, pen_width_px_ - options_.pen_step_px); break;
        case 'z': UndoStroke(); break;
        case 'c': show_cameras_ = !show_cameras_; scene_dirty_ = true; break;
        case '1': case '2': case '3': case '4': shots_view_ = false; break;
        default: break;
      }
      if (shots_view_) continue;
    }
    switch (c) {
      case 'o': tool_ = ModelTool::kOrbit; break;
      case 'p': tool_ = ModelTool::kPlane; break;
      case 'l': tool_ = ModelTool::kLassoDelete; break;
      case 'k': tool_ = ModelTool::kLassoKeep; break;
      case 'b': tool_ = ModelTool::kBox; break;
      case 'm': tool_ = ModelTool::kMeasure; break;
      case 'c': show_cameras_ = !show_cameras_; scene_dirty_ = true; break;
      case '1': layer_ = ModelLayer::kSparse; scene_dirty_ = true; break;
      case '2': if (layers_.fused) { layer_ = ModelLayer::kDense; scene_dirty_ = true; } break;
      case '3': if (editor_) { layer_ = ModelLayer::kCleaned; scene_dirty_ = true; } break;
      case '4': if (layers_.mesh) { layer_ = ModelLayer::kMesh; scene_dirty_ = true; } break;
      case 'X': orbit_.azimuth_deg = 0.0; orbit_.elevation_deg = 0.0; break;
      case 'Y': orbit_.azimuth_deg = 90.0; orbit_.elevation_deg = 0.0; break;
      case 'Z': orbit_.azimuth_deg = -90.0; orbit_.elevation_deg = 89.0; break;
      default: break;
    }
  }

  const Eigen::AlignedBox2d viewport = Box(0, 0, std::max(16.0, static_cast<double>(width - kPanelWidth)), height);
  layout_.viewport = viewport;
  // The view of the previous frame's layout handles this frame's mouse.
  if (layout_.view.width != static_cast<int>(viewport.sizes().x()) ||
      layout_.view.height != static_cast<int>(viewport.sizes().y()))
    layout_.view = orbit_.Camera(static_cast<int>(viewport.sizes().x()), static_cast<int>(viewport.sizes().y()));
  layout_.shot_rect = Eigen::AlignedBox2d();
  bool same_picture = false;
  if (shots_view_) {
    LoadShot();
    if (!shot_image_.empty()) layout_.shot_rect = FitImageRect(viewport, shot_image_.size());
    HandleShots(input);
  } else {
    HandleViewport(input, viewport);
    layout_.view = orbit_.Camera(static_cast<int>(viewport.sizes().x()), static_cast<int>(viewport.sizes().y()));
    const bool moving = still_s_ < options_.still_after_s;
    if (scene_dirty_ || moving != scene_moving_) RebuildScene(moving);
    SceneRenderOptions render;
    render.msaa_samples = moving ? 1 : 4;
    render.background = Eigen::Vector3f(0.12f, 0.12f, 0.14f);
    // A still view of an unchanged scene is the picture already drawn: full
    // detail costs nothing once the person stops moving.
    const ViewCamera& v = layout_.view;
    same_picture = !view_image_.empty() && drawn_serial_ == scene_serial_ && drawn_view_.eye == v.eye &&
                   drawn_view_.target == v.target && drawn_view_.up == v.up && drawn_view_.width == v.width &&
                   drawn_view_.height == v.height && drawn_msaa_ == render.msaa_samples;
    if (!same_picture) {
      StatusOr<cv::Mat> rendered = renderer_->Render(scene_, layout_.view, render);
      VS_RETURN_IF_ERROR(rendered.status());
      view_image_ = std::move(*rendered);
      drawn_serial_ = scene_serial_;
      drawn_view_ = layout_.view;
      drawn_msaa_ = render.msaa_samples;
    }
  }

  // The 3D view is drawn before the frame starts: the renderer binds a framebuffer of its own.
  VS_RETURN_IF_ERROR(imgui_->BeginFrame(width, height, input));

  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(static_cast<float>(width), static_cast<float>(height)));
  ImGui::Begin("model", nullptr,
               ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoBringToFrontOnFocus |
                   ImGuiWindowFlags_NoBackground);
  // The viewport to its edges: the window's own clip rect leaves out half its padding.
  ImGui::GetWindowDrawList()->PushClipRect(ToIm(viewport.min()), ToIm(viewport.max()), false);
  if (shots_view_) {
    DrawShot(viewport);
  } else {
    ImTextureID view_texture = same_picture ? imgui_->Texture("model_view") : nullptr;
    if (view_texture == nullptr) view_texture = imgui_->Texture("model_view", view_image_);
    ImGui::GetWindowDrawList()->AddImage(view_texture, ToIm(viewport.min()), ToIm(viewport.max()));
    DrawOverlays(viewport);
  }
  ImGui::GetWindowDrawList()->PopClipRect();
  ImGui::SetCursorScreenPos(ImVec2(static_cast<float>(viewport.max().x() + 8), 8.0f));
  ImGui::BeginChild("model_panel", ImVec2(kPanelWidth - 16.0f, static_cast<float>(height - 16)), false);
  bool quit = false;
  DrawPanel(input, &quit);
  ImGui::EndChild();
  ImGui::End();
  StatusOr<cv::Mat> image = imgui_->EndFrameToImage();
  VS_RETURN_IF_ERROR(image.status());
  out.image = std::move(*image);
  out.quit = quit;
  return out;
}

std::string ModelScreen::shot_name() const {
  if (shot_ids_.empty()) return "";
  return layers_.model.images.at(shot_ids_[shot_index_]).name;
}

std::string ModelScreen::ScribblesPath() const {
  return (fs::path(layers_.session_dir) / "masks" / "scribbles.json").string();
}

Status ModelScreen::SaveStrokes() {
  const fs::path path = ScribblesPath();
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec)
    return Status(StatusCode::kIoError, "cannot create " + path.parent_path().string() + ": " + ec.message() +
                                            "; check the session folder's permissions");
  if (scribbles_unreadable_) {
    // The file the screen could not read stays, aside: it may be worth mending by hand.
    const fs::path aside = path.string() + ".unreadable";
    fs::rename(path, aside, ec);
    if (ec)
      return Status(StatusCode::kIoError, "cannot move " + path.string() + " aside to " + aside.string() + ": " +
                                              ec.message() + "; move it away by hand");
    scribbles_unreadable_ = false;
    strokes_note_ = path.string() + " did not parse: kept as " + aside.string();
  }
  return WriteFileDurably(path.string(), StrokesToJson(strokes_));
}

void ModelScreen::LoadStrokes() {
  strokes_.clear();
  const std::string path = ScribblesPath();
  std::error_code ec;
  if (!fs::exists(path, ec)) return;
  StatusOr<std::vector<Stroke>> read = ReadStrokes(path);
  if (!read.ok()) {
    scribbles_unreadable_ = true;
    strokes_note_ = "strokes not loaded: " + read.status().message() + " (the first new stroke moves it aside)";
    return;
  }
  // Strokes on shots the model no longer has, or outside them, stay (they are
  // the person's), but Segment with strokes would refuse them: say so.
  std::map<std::string, cv::Size> sizes;
  for (const auto& [id, image] : layers_.model.images) {
    const auto camera = layers_.model.cameras.find(image.camera_id);
    if (camera != layers_.model.cameras.end())
      sizes[image.name] = cv::Size(camera->second.intrinsics.width, camera->second.intrinsics.height);
  }
  if (Status checked = CheckStrokes(*read, sizes, path); !checked.ok())
    strokes_note_ = checked.message() + " (Undo stroke [z] removes the newest strokes)";
  strokes_ = std::move(*read);
}

void ModelScreen::ShowShot(int index) {
  const int n = static_cast<int>(shot_ids_.size());
  if (n == 0) return;
  const int wrapped = ((index % n) + n) % n;
  if (wrapped == shot_index_) return;
  shot_index_ = wrapped;
  shot_loaded_ = false;
  drawing_.reset();  // a stroke belongs to the shot it was started on
  drawing_button_ = -1;
}

// The shown shot's image and mask, and the picture drawn: the mask tints the
// object and darkens the background, so both the shot and its mask are seen.
void ModelScreen::LoadShot() {
  if (shot_loaded_ || shot_ids_.empty()) return;
  shot_loaded_ = true;
  shot_uploaded_ = false;
  shot_image_.release();
  shot_mask_.release();
  shot_picture_.release();
  shot_note_.clear();
  const image_id_t id = shot_ids_[shot_index_];
  const std::string name = layers_.model.images.at(id).name;
  const auto path = layers_.image_paths.find(id);
  if (path == layers_.image_paths.end()) {
    shot_note_ = "the file of shot " + name + " is not in the session: restore it to draw strokes on it";
    return;
  }
  shot_image_ = cv::imread(path->second, cv::IMREAD_COLOR);
  if (shot_image_.empty()) {
    shot_note_ = path->second + " does not decode as an image: restore it to draw strokes on it";
    return;
  }
  const fs::path mask_path = fs::path(layers_.session_dir) / "masks" / (name + ".png");
  std::error_code ec;
  if (fs::is_regular_file(mask_path, ec)) {
    cv::Mat mask = cv::imread(mask_path.string(), cv::IMREAD_GRAYSCALE);
    if (mask.empty())
      shot_note_ = mask_path.string() + " does not decode: run Segment again";
    else if (mask.size() != shot_image_.size())
      shot_note_ = mask_path.string() + " is not the shot's size: run Segment again";
    else
      shot_mask_ = mask;
  }
  if (shot_mask_.empty()) {
    shot_picture_ = shot_image_;
    return;
  }
  cv::Mat tinted;
  cv::addWeighted(shot_image_, 1.0 - kMaskTint, cv::Mat(shot_image_.size(), CV_8UC3, kMaskTintBgr), kMaskTint, 0.0,
                  tinted);
  shot_image_.convertTo(shot_picture_, CV_8UC3, kBackgroundShade);
  tinted.copyTo(shot_picture_, shot_mask_ > 127);
}

void ModelScreen::HandleShots(const GuiInput& input) {
  const Eigen::Vector2d mouse(input.mouse_x, input.mouse_y);
  const Eigen::AlignedBox2d& rect = layout_.shot_rect;
  const bool has_picture = !shot_image_.empty() && !rect.isEmpty();
  // Inside the image: a stroke's points never leave it (CheckStrokes).
  auto pixel_of = [&](const Eigen::Vector2d& window) {
    const Eigen::Vector2d p = ShotPixelFromWindow(rect, shot_image_.size(), window);
    return Eigen::Vector2d(std::clamp(p.x(), 0.0, std::nextafter(static_cast<double>(shot_image_.cols), 0.0)),
                           std::clamp(p.y(), 0.0, std::nextafter(static_cast<double>(shot_image_.rows), 0.0)));
  };
  for (int b = 0; b < 3; ++b) {
    const bool down = input.mouse_down[b];
    const bool pressed = down && !was_down_[b];
    const bool released = !down && was_down_[b];
    // Left: the pen's label (object unless g chose background); right: background.
    if (pressed && b < 2 && !drawing_ && has_picture && rect.contains(mouse)) {
      Stroke stroke;
      stroke.image = shot_name();
      stroke.label = b == 1 ? StrokeLabel::kBackground : pen_label_;
      stroke.width_px = pen_width_px_;
      drawing_ = stroke;
      drawing_button_ = b;
    }
    if (drawing_ && b == drawing_button_ && (down || released)) {
      const Eigen::Vector2d p = pixel_of(mouse);
      if (drawing_->points.empty() || p != drawing_->points.back()) drawing_->points.push_back(p);
    }
    if (released && drawing_ && b == drawing_button_) {
      strokes_.push_back(std::move(*drawing_));
      drawing_.reset();
      drawing_button_ = -1;
      const Stroke& stroke = strokes_.back();
      const Status saved = SaveStrokes();
      message_ = std::string(StrokeLabelName(stroke.label)) + " stroke " + std::to_string(strokes_.size()) + " on " +
                 stroke.image + " (" + Fixed(stroke.width_px, 0) + " px, " + std::to_string(stroke.points.size()) +
                 " points)" + (saved.ok() ? "" : "; not saved: " + saved.message());
    }
    was_down_[b] = down;
  }
  last_mouse_ = mouse;
}

void ModelScreen::UndoStroke() {
  if (strokes_.empty()) {
    message_ = "no stroke to undo";
    return;
  }
  const Stroke removed = strokes_.back();
  strokes_.pop_back();
  const Status saved = SaveStrokes();
  message_ = std::string("removed the ") + StrokeLabelName(removed.label) + " stroke on " + removed.image + "; " +
             std::to_string(strokes_.size()) + " left" + (saved.ok() ? "" : "; not saved: " + saved.message());
}

void ModelScreen::DrawShot(const Eigen::AlignedBox2d& viewport) {
  ImDrawList* draw = ImGui::GetWindowDrawList();
  draw->AddRectFilled(ToIm(viewport.min()), ToIm(viewport.max()), IM_COL32(30, 30, 34, 255));
  const Eigen::AlignedBox2d& rect = layout_.shot_rect;
  const std::string name = shot_name();
  if (!shot_picture_.empty() && !rect.isEmpty()) {
    // The picture changes with the shot and its mask only: uploaded then.
    ImTextureID texture = shot_uploaded_ ? imgui_->Texture("shot_view") : nullptr;
    if (texture == nullptr) {
      texture = imgui_->Texture("shot_view", shot_picture_);
      shot_uploaded_ = true;
    }
    draw->AddImage(texture, ToIm(rect.min()), ToIm(rect.max()));
    const cv::Size size = shot_image_.size();
    const double scale = rect.sizes().x() / size.width;
    // A stroke as the rasterizer paints it: a polyline of the pen's width with round ends.
    auto draw_stroke = [&](const Stroke& stroke) {
      const ImU32 color = stroke.label == StrokeLabel::kObject ? kObjectStrokeColor : kBackgroundStrokeColor;
      const float radius = static_cast<float>(0.5 * stroke.width_px * scale);
      std::vector<ImVec2> points;
      for (const Eigen::Vector2d& p : stroke.points) points.push_back(ToIm(WindowFromShotPixel(rect, size, p)));
      if (points.size() > 1)
        draw->AddPolyline(points.data(), static_cast<int>(points.size()), color, ImDrawFlags_None, 2.0f * radius);
      for (const ImVec2& p : points) draw->AddCircleFilled(p, radius, color);
    };
    draw->PushClipRect(ToIm(rect.min()), ToIm(rect.max()), true);
    for (const Stroke& stroke : strokes_)
      if (stroke.image == name) draw_stroke(stroke);
    if (drawing_) draw_stroke(*drawing_);
    // The pen under the cursor, its width and label.
    if (rect.contains(last_mouse_))
      draw->AddCircle(ToIm(last_mouse_), static_cast<float>(0.5 * pen_width_px_ * scale),
                      pen_label_ == StrokeLabel::kObject ? kObjectStrokeColor : kBackgroundStrokeColor, 0, 1.5f);
    draw->PopClipRect();
  }
  const std::string title = "shot " + std::to_string(shot_index_ + 1) + "/" + std::to_string(shot_ids_.size()) +
                            "  " + name + (shot_mask_.empty() ? "  (no mask yet)" : "  mask: masks/" + name + ".png");
  const Eigen::Vector2d at = viewport.min() + Eigen::Vector2d(10, 8);
  draw->AddText(ToIm(at + Eigen::Vector2d(1, 1)), IM_COL32(0, 0, 0, 255), title.c_str());
  draw->AddText(ToIm(at), IM_COL32(255, 255, 255, 255), title.c_str());
  if (!shot_note_.empty())
    draw->AddText(ToIm(at + Eigen::Vector2d(0, 20)), IM_COL32(255, 170, 40, 255), shot_note_.c_str());
}

void ModelScreen::DrawShotsPanel() {
  ImGui::Text("shot %d of %d: %s", shot_index_ + 1, shot_count(), shot_name().c_str());
  if (PanelButton("Previous shot [", true, true)) ShowShot(shot_index_ - 1);
  ImGui::SameLine();
  if (PanelButton("Next shot ]", true, true)) ShowShot(shot_index_ + 1);
  ImGui::TextWrapped("drag on the shot: left = %s, right = background", StrokeLabelName(pen_label_));
  if (ImGui::RadioButton("object [o]", pen_label_ == StrokeLabel::kObject)) pen_label_ = StrokeLabel::kObject;
  layout_.buttons.emplace_back("object [o]", LastItemBox());
  ImGui::SameLine(140.0f);
  if (ImGui::RadioButton("background [g]", pen_label_ == StrokeLabel::kBackground))
    pen_label_ = StrokeLabel::kBackground;
  layout_.buttons.emplace_back("background [g]", LastItemBox());
  ImGui::Text("pen %.0f px [+/-]", pen_width_px_);
  int on_shot = 0;
  for (const Stroke& stroke : strokes_) on_shot += stroke.image == shot_name();
  ImGui::Text("strokes: %zu (%d on this shot)", strokes_.size(), on_shot);
  if (PanelButton("Undo stroke [z]", !strokes_.empty())) UndoStroke();
  ImGui::TextWrapped("saved to masks/scribbles.json; Segment with strokes (Enter) segments every shot");
  if (!strokes_note_.empty()) ImGui::TextWrapped("note: %s", strokes_note_.c_str());
}

}  // namespace viewsphere
