#include "recon/cloud/edits.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgproc.hpp>

#include "capture/durable_file.h"
#include "recon/sfm/camera.h"

namespace viewsphere {
namespace {
namespace fs = std::filesystem;
using json = nlohmann::json;
using open3d::geometry::PointCloud;

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

// Even-odd rule; a point on an edge may fall either way.
bool InsidePolygon(const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& p) {
  bool inside = false;
  for (size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[j];
    if ((a.y() > p.y()) != (b.y() > p.y())) {
      const double x_cross = a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
      if (p.x() < x_cross) inside = !inside;
    }
  }
  return inside;
}

// Projects model points to pixels (COLMAP convention); nullopt behind the camera.
using Projector = std::function<std::optional<Eigen::Vector2d>(const Eigen::Vector3d&)>;

// A model image's camera, with its distortion, as a projector.
struct ImageProjection {
  int width = 0;
  int height = 0;
  Projector project;
};

StatusOr<ImageProjection> ProjectionOf(const SparseModel& model, const ModelImage& image) {
  const auto camera = model.cameras.find(image.camera_id);
  if (camera == model.cameras.end())
    return Status(StatusCode::kCorrupt, "the model's image " + image.name + " has no camera");
  VS_RETURN_IF_ERROR(CheckSfmCamera(camera->second.intrinsics));
  const SfmCameraModel camera_model = *SfmCameraModelFromName(camera->second.intrinsics.model);
  const std::vector<double> params = camera->second.intrinsics.params;
  const Rigid3d cam_from_world = image.cam_from_world;
  ImageProjection out;
  out.width = camera->second.intrinsics.width;
  out.height = camera->second.intrinsics.height;
  out.project = [camera_model, params, cam_from_world](const Eigen::Vector3d& x) -> std::optional<Eigen::Vector2d> {
    const Eigen::Vector3d x_cam = cam_from_world * x;
    if (x_cam.z() <= 0.0) return std::nullopt;
    return SfmProject(camera_model, params, x_cam.head<2>() / x_cam.z());
  };
  return out;
}

StatusOr<std::vector<size_t>> SelectPolygon(const PolygonEdit& edit, const PointCloud& cloud,
                                            const std::vector<size_t>& candidates, const EditContext& context) {
  Projector project;
  if (edit.view) {
    const PolygonView view = *edit.view;
    project = [view](const Eigen::Vector3d& x) -> std::optional<Eigen::Vector2d> {
      const Eigen::Vector3d x_cam = view.cam_from_model * x;
      if (x_cam.z() <= 0.0) return std::nullopt;
      return Eigen::Vector2d(view.focal_px * x_cam.head<2>() / x_cam.z() + view.principal_px);
    };
  } else {
    if (context.model == nullptr) {
      return Status(StatusCode::kFailedPrecondition,
                    "a polygon edit needs the session's model (SESSION/model) to project the points");
    }
    const ModelImage* image = context.model->FindImageByName(edit.image_name);
    if (image == nullptr) {
      return Status(StatusCode::kNotFound, "polygon edit: the model has no image named '" + edit.image_name +
                                               "'; use a model image name such as '" +
                                               (context.model->images.empty()
                                                    ? std::string("0001.jpg")
                                                    : context.model->images.begin()->second.name) +
                                               "'");
    }
    StatusOr<ImageProjection> projection = ProjectionOf(*context.model, *image);
    if (!projection.ok()) return projection.status();
    project = std::move(projection->project);
  }
  std::vector<size_t> removed;
  for (size_t index : candidates) {
    const std::optional<Eigen::Vector2d> pixel = project(cloud.points_[index]);
    const bool inside = pixel && InsidePolygon(edit.polygon_px, *pixel);
    if (inside != edit.keep_inside) removed.push_back(index);
  }
  return removed;
}

StatusOr<std::vector<size_t>> SelectMasked(const MaskEdit& edit, const PointCloud& cloud,
                                           const std::vector<size_t>& candidates, const EditContext& context) {
  if (context.masks == nullptr || context.masks->empty()) {
    return Status(StatusCode::kFailedPrecondition,
                  "keep_masks needs the session's object masks (SESSION/masks/<image name>.png); run "
                  "`viewsphere segment SESSION` first");
  }
  if (context.model == nullptr) {
    return Status(StatusCode::kFailedPrecondition,
                  "keep_masks needs the session's model (SESSION/model) to project the points into the masks");
  }
  struct MaskedView {
    ImageProjection projection;
    cv::Mat background;  // CV_8UC1, non-zero where the dilated mask is 0
  };
  std::vector<MaskedView> views;
  const int side = 2 * edit.dilate_px + 1;
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(side, side));
  for (const auto& [name, mask] : *context.masks) {
    // A mask of an image the model no longer has (a removed shot) says nothing about it.
    const ModelImage* image = context.model->FindImageByName(name);
    if (image == nullptr) continue;
    StatusOr<ImageProjection> projection = ProjectionOf(*context.model, *image);
    if (!projection.ok()) return projection.status();
    if (mask.mask.empty() || mask.mask.type() != CV_8UC1) {
      return Status(StatusCode::kInvalidArgument,
                    mask.path + " is not a one-channel 8-bit mask (255 = object, 0 = background); run `viewsphere "
                                "segment SESSION` again");
    }
    if (mask.mask.cols != projection->width || mask.mask.rows != projection->height) {
      return Status(StatusCode::kInvalidArgument,
                    mask.path + " is " + std::to_string(mask.mask.cols) + "x" + std::to_string(mask.mask.rows) +
                        " but its shot's camera is " + std::to_string(projection->width) + "x" +
                        std::to_string(projection->height) + "; masks must have their shot's size (run `viewsphere "
                        "segment SESSION` again)");
    }
    MaskedView view;
    view.projection = std::move(*projection);
    // Into a new matrix: the context's masks are not ours to change.
    cv::Mat dilated;
    if (edit.dilate_px > 0) cv::dilate(mask.mask, dilated, kernel);
    view.background = (edit.dilate_px > 0 ? dilated : mask.mask) == 0;
    views.push_back(std::move(view));
  }
  if (views.empty()) {
    return Status(StatusCode::kFailedPrecondition,
                  "keep_masks: none of the " + std::to_string(context.masks->size()) + " masks (" +
                      context.masks->begin()->second.path +
                      ", ...) belongs to an image of the model; run `viewsphere segment SESSION` again");
  }
  if (context.progress) {
    context.progress("keep_masks: " + std::to_string(views.size()) + " masks, dilated by " +
                     std::to_string(edit.dilate_px) + " px");
  }
  std::vector<size_t> removed;
  for (size_t index : candidates) {
    int counted = 0;
    int background = 0;
    for (const MaskedView& view : views) {
      const std::optional<Eigen::Vector2d> pixel = view.projection.project(cloud.points_[index]);
      // Negated comparisons also drop NaN pixels.
      if (!pixel || !(pixel->x() >= 0.0 && pixel->x() < view.projection.width && pixel->y() >= 0.0 &&
                      pixel->y() < view.projection.height))
        continue;
      ++counted;
      // Pixel (u, v) lies in column floor(u), row floor(v) (COLMAP's convention).
      const int col = std::min(static_cast<int>(pixel->x()), view.projection.width - 1);
      const int row = std::min(static_cast<int>(pixel->y()), view.projection.height - 1);
      if (view.background.at<uint8_t>(row, col)) ++background;
    }
    if (background >= edit.min_background_views &&
        static_cast<double>(background) > edit.max_background_fraction * static_cast<double>(counted))
      removed.push_back(index);
  }
  return removed;
}

std::vector<size_t> SelectPlane(const DeletePlaneEdit& edit, const PointCloud& cloud,
                                const std::vector<size_t>& candidates) {
  const double norm = edit.plane.head<3>().norm();
  const Eigen::Vector4d plane = edit.plane / norm;
  std::vector<size_t> removed;
  for (size_t index : candidates) {
    const double r = plane.head<3>().dot(cloud.points_[index]) + plane[3];
    if (std::abs(r) <= edit.distance || (edit.below && r < 0.0)) removed.push_back(index);
  }
  return removed;
}

std::vector<size_t> SelectBox(const DeleteBoxEdit& edit, const PointCloud& cloud, const std::vector<size_t>& candidates) {
  const Eigen::Matrix3d box_from_model = edit.rotation.normalized().toRotationMatrix().transpose();
  std::vector<size_t> removed;
  for (size_t index : candidates) {
    const Eigen::Vector3d x = box_from_model * (cloud.points_[index] - edit.center);
    if ((x.cwiseAbs().array() <= edit.half_size.array()).all()) removed.push_back(index);
  }
  return removed;
}

// --- JSON ---

json Vec(const Eigen::VectorXd& v) {
  json out = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(v[i]);
  return out;
}

json OptionsToJson(const CleanupOptions& o) {
  return json{{"crop_to_volume", o.crop_to_volume},
              {"crop_margin", o.crop_margin},
              {"remove_outliers", o.remove_outliers},
              {"outlier_neighbors", o.outlier_neighbors},
              {"outlier_std_ratio", o.outlier_std_ratio},
              {"remove_plane", o.remove_plane},
              {"plane_distance_spacings", o.plane_distance_spacings},
              {"plane_iterations", o.plane_iterations},
              {"plane_max_angle_deg", o.plane_max_angle_deg},
              {"plane_band", o.plane_band},
              {"plane_search_margin", o.plane_search_margin},
              {"plane_min_fraction", o.plane_min_fraction},
              {"plane_thickness_sigmas", o.plane_thickness_sigmas},
              {"keep_central_components", o.keep_central_components},
              {"cluster_eps_spacings", o.cluster_eps_spacings},
              {"cluster_min_points", o.cluster_min_points},
              {"cluster_min_fraction", o.cluster_min_fraction},
              {"min_points", o.min_points},
              {"seed", o.seed}};
}

json EditToJson(const CloudEdit& edit) {
  return std::visit(
      Overloaded{
          [](const DeletePlaneEdit& e) {
            return json{{"op", "delete_plane"}, {"plane", Vec(e.plane)}, {"distance", e.distance}, {"below", e.below}};
          },
          [](const PolygonEdit& e) {
            json polygon = json::array();
            for (const Eigen::Vector2d& p : e.polygon_px) polygon.push_back({p.x(), p.y()});
            json out{{"op", e.keep_inside ? "keep_polygon" : "delete_polygon"}, {"polygon_px", polygon}};
            if (e.view) {
              const Eigen::Quaterniond& q = e.view->cam_from_model.rotation;
              out["view"] = json{{"cam_from_model", {{"rotation_wxyz", {q.w(), q.x(), q.y(), q.z()}},
                                                     {"translation", Vec(e.view->cam_from_model.translation)}}},
                                 {"focal_px", e.view->focal_px},
                                 {"principal_px", Vec(e.view->principal_px)}};
            } else {
              out["image"] = e.image_name;
            }
            return out;
          },
          [](const DeleteBoxEdit& e) {
            const Eigen::Quaterniond q = e.rotation;
            return json{{"op", "delete_box"},
                        {"center", Vec(e.center)},
                        {"rotation_wxyz", {q.w(), q.x(), q.y(), q.z()}},
                        {"half_size", Vec(e.half_size)}};
          },
          [](const AutomaticEdit& e) { return json{{"op", "automatic"}, {"options", OptionsToJson(e.options)}}; },
          [](const MaskEdit& e) {
            return json{{"op", "keep_masks"},
                        {"max_background_fraction", e.max_background_fraction},
                        {"min_background_views", e.min_background_views},
                        {"dilate_px", e.dilate_px}};
          },
      },
      edit);
}

// Reads typed fields of one JSON object, naming "<where>.<field>" in errors.
class FieldReader {
 public:
  FieldReader(const json& object, std::string where) : object_(object), where_(std::move(where)) {}

  Status Error(const std::string& field, const std::string& what) const {
    return Status(StatusCode::kCorrupt, where_ + "." + field + ": " + what);
  }
  bool Has(const std::string& field) const { return object_.contains(field); }

  Status Number(const std::string& field, double* out, bool required = true) const {
    if (!object_.contains(field)) return required ? Error(field, "missing (a number)") : Status::Ok();
    const json& v = object_.at(field);
    if (!v.is_number()) return Error(field, "expected a number, got " + v.dump());
    *out = v.get<double>();
    if (!std::isfinite(*out)) return Error(field, "not finite");
    return Status::Ok();
  }
  template <typename Int>
  Status Integer(const std::string& field, Int* out) const {
    if (!object_.contains(field)) return Status::Ok();
    const json& v = object_.at(field);
    if (!v.is_number_integer()) return Error(field, "expected an integer, got " + v.dump());
    *out = v.get<Int>();
    return Status::Ok();
  }
  Status Bool(const std::string& field, bool* out) const {
    if (!object_.contains(field)) return Status::Ok();
    const json& v = object_.at(field);
    if (!v.is_boolean()) return Error(field, "expected true or false, got " + v.dump());
    *out = v.get<bool>();
    return Status::Ok();
  }
  Status Vector(const std::string& field, int size, Eigen::VectorXd* out) const {
    if (!object_.contains(field)) return Error(field, "missing (an array of " + std::to_string(size) + " numbers)");
    const json& v = object_.at(field);
    if (!v.is_array() || static_cast<int>(v.size()) != size)
      return Error(field, "expected an array of " + std::to_string(size) + " numbers, got " + v.dump());
    out->resize(size);
    for (int i = 0; i < size; ++i) {
      if (!v[i].is_number()) return Error(field, "element " + std::to_string(i) + " is not a number");
      (*out)[i] = v[i].get<double>();
    }
    if (!out->allFinite()) return Error(field, "not finite");
    return Status::Ok();
  }
  Status String(const std::string& field, std::string* out) const {
    if (!object_.contains(field)) return Error(field, "missing (a string)");
    const json& v = object_.at(field);
    if (!v.is_string()) return Error(field, "expected a string, got " + v.dump());
    *out = v.get<std::string>();
    return Status::Ok();
  }
  const json& at(const std::string& field) const { return object_.at(field); }
  const std::string& where() const { return where_; }

 private:
  const json& object_;
  std::string where_;
};

Status ParseOptions(const json& object, const std::string& where, CleanupOptions* o) {
  if (!object.is_object()) return Status(StatusCode::kCorrupt, where + ": expected an object");
  static const char* kKnown[] = {"crop_to_volume",         "crop_margin",        "remove_outliers",
                                 "outlier_neighbors",      "outlier_std_ratio",  "remove_plane",
                                 "plane_distance_spacings", "plane_iterations",  "plane_max_angle_deg",
                                 "plane_band",             "plane_search_margin", "plane_min_fraction",
                                 "plane_thickness_sigmas",
                                 "keep_central_components", "cluster_eps_spacings", "cluster_min_points",
                                 "cluster_min_fraction",   "min_points",         "seed"};
  for (const auto& item : object.items()) {
    if (std::find_if(std::begin(kKnown), std::end(kKnown), [&](const char* k) { return item.key() == k; }) ==
        std::end(kKnown)) {
      return Status(StatusCode::kCorrupt, where + "." + item.key() + ": unknown option");
    }
  }
  const FieldReader r(object, where);
  VS_RETURN_IF_ERROR(r.Bool("crop_to_volume", &o->crop_to_volume));
  VS_RETURN_IF_ERROR(r.Number("crop_margin", &o->crop_margin, false));
  VS_RETURN_IF_ERROR(r.Bool("remove_outliers", &o->remove_outliers));
  VS_RETURN_IF_ERROR(r.Integer("outlier_neighbors", &o->outlier_neighbors));
  VS_RETURN_IF_ERROR(r.Number("outlier_std_ratio", &o->outlier_std_ratio, false));
  VS_RETURN_IF_ERROR(r.Bool("remove_plane", &o->remove_plane));
  VS_RETURN_IF_ERROR(r.Number("plane_distance_spacings", &o->plane_distance_spacings, false));
  VS_RETURN_IF_ERROR(r.Integer("plane_iterations", &o->plane_iterations));
  VS_RETURN_IF_ERROR(r.Number("plane_max_angle_deg", &o->plane_max_angle_deg, false));
  VS_RETURN_IF_ERROR(r.Number("plane_band", &o->plane_band, false));
  VS_RETURN_IF_ERROR(r.Number("plane_search_margin", &o->plane_search_margin, false));
  VS_RETURN_IF_ERROR(r.Number("plane_min_fraction", &o->plane_min_fraction, false));
  VS_RETURN_IF_ERROR(r.Number("plane_thickness_sigmas", &o->plane_thickness_sigmas, false));
  VS_RETURN_IF_ERROR(r.Bool("keep_central_components", &o->keep_central_components));
  VS_RETURN_IF_ERROR(r.Number("cluster_eps_spacings", &o->cluster_eps_spacings, false));
  VS_RETURN_IF_ERROR(r.Integer("cluster_min_points", &o->cluster_min_points));
  VS_RETURN_IF_ERROR(r.Number("cluster_min_fraction", &o->cluster_min_fraction, false));
  VS_RETURN_IF_ERROR(r.Integer("min_points", &o->min_points));
  VS_RETURN_IF_ERROR(r.Integer("seed", &o->seed));
  const Status check = o->Check();
  if (!check.ok()) return Status(StatusCode::kCorrupt, where + ": " + check.message());
  return Status::Ok();
}

StatusOr<CloudEdit> ParseEdit(const json& object, const std::string& where) {
  if (!object.is_object()) return Status(StatusCode::kCorrupt, where + ": expected an object with an \"op\"");
  const FieldReader r(object, where);
  std::string op;
  VS_RETURN_IF_ERROR(r.String("op", &op));
  CloudEdit edit;
  if (op == "delete_plane") {
    DeletePlaneEdit e;
    Eigen::VectorXd plane;
    VS_RETURN_IF_ERROR(r.Vector("plane", 4, &plane));
    e.plane = plane;
    VS_RETURN_IF_ERROR(r.Number("distance", &e.distance));
    VS_RETURN_IF_ERROR(r.Bool("below", &e.below));
    edit = e;
  } else if (op == "delete_polygon" || op == "keep_polygon") {
    PolygonEdit e;
    e.keep_inside = op == "keep_polygon";
    if (r.Has("view") == r.Has("image"))
      return r.Error("image", "give exactly one of \"image\" (a model image's camera) and \"view\" (a pinhole view)");
    if (r.Has("image")) {
      VS_RETURN_IF_ERROR(r.String("image", &e.image_name));
    } else {
      const json& view = r.at("view");
      if (!view.is_object()) return r.Error("view", "expected {\"cam_from_model\", \"focal_px\", \"principal_px\"}");
      const FieldReader v(view, r.where() + ".view");
      if (!v.Has("cam_from_model") || !v.at("cam_from_model").is_object())
        return v.Error("cam_from_model", "missing ({\"rotation_wxyz\", \"translation\"})");
      const FieldReader pose(v.at("cam_from_model"), v.where() + ".cam_from_model");
      Eigen::VectorXd rotation, translation, principal;
      VS_RETURN_IF_ERROR(pose.Vector("rotation_wxyz", 4, &rotation));
      VS_RETURN_IF_ERROR(pose.Vector("translation", 3, &translation));
      if (rotation.norm() < 1e-12) return pose.Error("rotation_wxyz", "zero quaternion");
      PolygonView polygon_view;
      polygon_view.cam_from_model =
          Rigid3d(Eigen::Quaterniond(rotation[0], rotation[1], rotation[2], rotation[3]), translation);
      VS_RETURN_IF_ERROR(v.Number("focal_px", &polygon_view.focal_px));
      VS_RETURN_IF_ERROR(v.Vector("principal_px", 2, &principal));
      polygon_view.principal_px = principal;
      e.view = polygon_view;
    }
    if (!r.Has("polygon_px") || !r.at("polygon_px").is_array())
      return r.Error("polygon_px", "missing (an array of [u, v] pixel pairs)");
    const json& polygon = r.at("polygon_px");
    for (size_t i = 0; i < polygon.size(); ++i) {
      const json& p = polygon[i];
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
        return r.Error("polygon_px[" + std::to_string(i) + "]", "expected [u, v], got " + p.dump());
      e.polygon_px.emplace_back(p[0].get<double>(), p[1].get<double>());
    }
    edit = e;
  } else if (op == "delete_box") {
    DeleteBoxEdit e;
    Eigen::VectorXd center, rotation, half_size;
    VS_RETURN_IF_ERROR(r.Vector("center", 3, &center));
    VS_RETURN_IF_ERROR(r.Vector("half_size", 3, &half_size));
    e.center = center;
    e.half_size = half_size;
    if (r.Has("rotation_wxyz")) {
      VS_RETURN_IF_ERROR(r.Vector("rotation_wxyz", 4, &rotation));
      if (rotation.norm() < 1e-12) return r.Error("rotation_wxyz", "zero quaternion");
      // Stored as written (normalised when applied) so that the list round-trips bit for bit.
      e.rotation = Eigen::Quaterniond(rotation[0], rotation[1], rotation[2], rotation[3]);
    }
    edit = e;
  } else if (op == "automatic") {
    AutomaticEdit e;
    if (r.Has("options")) VS_RETURN_IF_ERROR(ParseOptions(r.at("options"), where + ".options", &e.options));
    edit = e;
  } else if (op == "keep_masks") {
    // Unknown fields are refused: a misspelt one would silently take its default.
    static const char* kKnown[] = {"op", "max_background_fraction", "min_background_views", "dilate_px"};
    for (const auto& item : object.items()) {
      if (std::find_if(std::begin(kKnown), std::end(kKnown), [&](const char* k) { return item.key() == k; }) ==
          std::end(kKnown))
        return r.Error(item.key(), "unknown field (max_background_fraction, min_background_views, dilate_px)");
    }
    MaskEdit e;
    VS_RETURN_IF_ERROR(r.Number("max_background_fraction", &e.max_background_fraction, false));
    VS_RETURN_IF_ERROR(r.Integer("min_background_views", &e.min_background_views));
    VS_RETURN_IF_ERROR(r.Integer("dilate_px", &e.dilate_px));
    edit = e;
  } else {
    return r.Error("op", "unknown operation '" + op +
                             "' (delete_plane, delete_polygon, keep_polygon, delete_box, automatic, keep_masks)");
  }
  const Status check = std::visit(
      Overloaded{[](const AutomaticEdit& e) { return e.options.Check(); }, [](const auto& e) { return e.Check(); }},
      edit);
  if (!check.ok()) return Status(StatusCode::kCorrupt, where + ": " + check.message());
  return edit;
}

}  // namespace

Status DeletePlaneEdit::Check() const {
  if (!plane.allFinite() || plane.head<3>().norm() < 1e-12)
    return Status(StatusCode::kInvalidArgument, "delete_plane: the plane normal must be finite and non-zero");
  if (!(distance >= 0.0) || !std::isfinite(distance))
    return Status(StatusCode::kInvalidArgument, "delete_plane: distance must be >= 0");
  return Status::Ok();
}

Status PolygonView::Check() const {
  if (!cam_from_model.rotation.coeffs().allFinite() || !cam_from_model.translation.allFinite())
    return Status(StatusCode::kInvalidArgument, "polygon view: pose not finite");
  if (!(focal_px > 0.0) || !std::isfinite(focal_px))
    return Status(StatusCode::kInvalidArgument, "polygon view: focal_px must be > 0");
  if (!principal_px.allFinite()) return Status(StatusCode::kInvalidArgument, "polygon view: principal point not finite");
  return Status::Ok();
}

Status PolygonEdit::Check() const {
  if (view) {
    if (!image_name.empty())
      return Status(StatusCode::kInvalidArgument, "polygon edit: give a model image or a view, not both");
    VS_RETURN_IF_ERROR(view->Check());
  } else if (image_name.empty()) {
    return Status(StatusCode::kInvalidArgument, "polygon edit: image name is empty");
  }
  if (polygon_px.size() < 3)
    return Status(StatusCode::kInvalidArgument, "polygon edit: polygon_px needs at least 3 vertices, has " +
                                                    std::to_string(polygon_px.size()));
  for (const Eigen::Vector2d& p : polygon_px) {
    if (!p.allFinite()) return Status(StatusCode::kInvalidArgument, "polygon edit: vertex not finite");
  }
  return Status::Ok();
}

Status DeleteBoxEdit::Check() const {
  if (!center.allFinite()) return Status(StatusCode::kInvalidArgument, "delete_box: centre not finite");
  if (!rotation.coeffs().allFinite() || rotation.norm() < 1e-12)
    return Status(StatusCode::kInvalidArgument, "delete_box: rotation must be a finite non-zero quaternion");
  if (!(half_size.array() > 0.0).all() || !half_size.allFinite())
    return Status(StatusCode::kInvalidArgument, "delete_box: half_size must be > 0 on every axis");
  return Status::Ok();
}

Status MaskEdit::Check() const {
  if (!(max_background_fraction >= 0.0 && max_background_fraction < 1.0))
    return Status(StatusCode::kInvalidArgument, "keep_masks: max_background_fraction must be in [0, 1)");
  if (min_background_views < 1)
    return Status(StatusCode::kInvalidArgument, "keep_masks: min_background_views must be >= 1");
  // 100 px is far beyond any border tolerance and keeps the kernel small.
  if (dilate_px < 0 || dilate_px > 100)
    return Status(StatusCode::kInvalidArgument, "keep_masks: dilate_px must be in [0, 100]");
  return Status::Ok();
}

std::string EditName(const CloudEdit& edit) { return EditToJson(edit).at("op").get<std::string>(); }

StatusOr<std::vector<size_t>> SelectRemovedPoints(const CloudEdit& edit, const PointCloud& cloud,
                                                  const std::vector<size_t>& candidates, const EditContext& context) {
  return std::visit(
      Overloaded{
          [&](const DeletePlaneEdit& e) -> StatusOr<std::vector<size_t>> {
            VS_RETURN_IF_ERROR(e.Check());
            return SelectPlane(e, cloud, candidates);
          },
          [&](const PolygonEdit& e) -> StatusOr<std::vector<size_t>> {
            VS_RETURN_IF_ERROR(e.Check());
            return SelectPolygon(e, cloud, candidates, context);
          },
          [&](const DeleteBoxEdit& e) -> StatusOr<std::vector<size_t>> {
            VS_RETURN_IF_ERROR(e.Check());
            return SelectBox(e, cloud, candidates);
          },
          [&](const MaskEdit& e) -> StatusOr<std::vector<size_t>> {
            VS_RETURN_IF_ERROR(e.Check());
            return SelectMasked(e, cloud, candidates, context);
          },
          [&](const AutomaticEdit& e) -> StatusOr<std::vector<size_t>> {
            const std::shared_ptr<PointCloud> subset = cloud.SelectByIndex(candidates);
            StatusOr<CleanupResult> result = AutomaticCleanup(*subset, context.volume, e.options, context.progress);
            if (!result.ok()) return result.status();
            std::vector<size_t> removed;
            for (const CleanupStage& stage : result->stages) {
              for (size_t k : stage.removed) removed.push_back(candidates[k]);
            }
            std::sort(removed.begin(), removed.end());
            return removed;
          },
      },
      edit);
}

CloudEditor::CloudEditor(std::shared_ptr<const PointCloud> input)
    : input_(std::move(input)), removed_(input_->points_.size(), 0), num_alive_(input_->points_.size()) {}

size_t CloudEditor::num_input_points() const { return input_->points_.size(); }

std::vector<size_t> CloudEditor::KeptIndices() const {
  std::vector<size_t> kept;
  kept.reserve(num_alive_);
  for (size_t i = 0; i < removed_.size(); ++i) {
    if (!removed_[i]) kept.push_back(i);
  }
  return kept;
}

void CloudEditor::MarkRemoved(const std::vector<size_t>& indices, bool removed) {
  for (size_t i : indices) {
    VS_CHECK(removed_[i] != static_cast<char>(removed));
    removed_[i] = removed;
  }
  num_alive_ = removed ? num_alive_ - indices.size() : num_alive_ + indices.size();
}

StatusOr<size_t> CloudEditor::Apply(const CloudEdit& edit, const EditContext& context) {
  AppliedEdit applied;
  applied.edit = edit;
  const std::vector<size_t> candidates = KeptIndices();
  if (const auto* automatic = std::get_if<AutomaticEdit>(&edit)) {
    // Run the cleanup here rather than through SelectRemovedPoints to keep the per-stage counts.
    const std::shared_ptr<PointCloud> subset = input_->SelectByIndex(candidates);
    StatusOr<CleanupResult> result = AutomaticCleanup(*subset, context.volume, automatic->options, context.progress);
    if (!result.ok()) return result.status();
    applied.support_plane = result->plane;
    for (const CleanupStage& stage : result->stages) {
      applied.stages.emplace_back(stage.name, stage.removed.size());
      for (size_t k : stage.removed) applied.removed.push_back(candidates[k]);
    }
    std::sort(applied.removed.begin(), applied.removed.end());
  } else {
    StatusOr<std::vector<size_t>> removed = SelectRemovedPoints(edit, *input_, candidates, context);
    if (!removed.ok()) return removed.status();
    applied.removed = std::move(*removed);
  }
  MarkRemoved(applied.removed, true);
  const size_t count = applied.removed.size();
  applied_.push_back(std::move(applied));
  undone_.clear();
  return count;
}

bool CloudEditor::Undo() {
  if (applied_.empty()) return false;
  MarkRemoved(applied_.back().removed, false);
  undone_.push_back(std::move(applied_.back()));
  applied_.pop_back();
  return true;
}

bool CloudEditor::Redo() {
  if (undone_.empty()) return false;
  MarkRemoved(undone_.back().removed, true);
  applied_.push_back(std::move(undone_.back()));
  undone_.pop_back();
  return true;
}

std::vector<CloudEdit> CloudEditor::Edits() const {
  std::vector<CloudEdit> edits;
  for (const AppliedEdit& applied : applied_) edits.push_back(applied.edit);
  return edits;
}

std::shared_ptr<PointCloud> CloudEditor::Result() const { return input_->SelectByIndex(KeptIndices()); }

std::string EditListToJson(const std::vector<CloudEdit>& edits) {
  json list = json::array();
  for (const CloudEdit& edit : edits) list.push_back(EditToJson(edit));
  return json{{"version", 1}, {"edits", list}}.dump(2) + "\n";
}

StatusOr<std::vector<CloudEdit>> ParseEditList(const std::string& text, const std::string& source_name) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    // Byte offset -> line and column for the person fixing the file.
    const size_t offset = std::min<size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
    const size_t line = 1 + static_cast<size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(offset), '\n'));
    const size_t line_start = text.rfind('\n', offset == 0 ? 0 : offset - 1);
    const size_t column = offset - (line_start == std::string::npos ? 0 : line_start + 1) + 1;
    return Status(StatusCode::kCorrupt, source_name + ":" + std::to_string(line) + ":" + std::to_string(column) +
                                            ": not valid JSON (" + e.what() + ")");
  } catch (const json::exception& e) {
    // A number beyond double's range ("1e999") is out_of_range, not a parse
    // error (found by tests/fuzz/edits_fuzz).
    return Status(StatusCode::kCorrupt, source_name + ": not valid JSON (" + e.what() + ")");
  }
  if (!root.is_object() || !root.contains("edits") || !root.at("edits").is_array()) {
    return Status(StatusCode::kCorrupt, source_name + ": expected {\"version\": 1, \"edits\": [...]}");
  }
  if (root.contains("version") && root.at("version") != 1) {
    return Status(StatusCode::kCorrupt, source_name + ": version " + root.at("version").dump() +
                                            " is not supported (this build reads version 1)");
  }
  std::vector<CloudEdit> edits;
  const json& list = root.at("edits");
  for (size_t i = 0; i < list.size(); ++i) {
    StatusOr<CloudEdit> edit = ParseEdit(list[i], "edits[" + std::to_string(i) + "]");
    if (!edit.ok()) return Status(StatusCode::kCorrupt, source_name + ": " + edit.status().message());
    edits.push_back(std::move(*edit));
  }
  return edits;
}

StatusOr<std::vector<CloudEdit>> ReadEditList(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kNotFound, "edit list " + path + " does not exist or cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return ParseEditList(text.str(), path);
}

Status WriteEditList(const std::string& path, const std::vector<CloudEdit>& edits) {
  const std::string text = EditListToJson(edits);
  std::error_code ec;
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty()) fs::create_directories(parent, ec);
  return WriteFileDurably(path, std::string_view(text));
}

}  // namespace viewsphere
