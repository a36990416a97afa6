#include "recon/hull/session.h"

#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>

#include <nlohmann/json.hpp>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>

#include <open3d/geometry/PointCloud.h>

#include "capture/durable_file.h"
#include "recon/cloud/ply.h"
#include "recon/cloud/surface_mesh.h"
#include "recon/dense/depth_map_io.h"
#include "recon/segment/support.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/session_model.h"

namespace viewsphere {
namespace fs = std::filesystem;

Status HullSessionOptions::Check() const {
  VS_RETURN_IF_ERROR(hull.Check());
  VS_RETURN_IF_ERROR(mesh.Check());
  if (!(box_margin >= 0.0 && box_margin <= 2.0))
    return Status(StatusCode::kInvalidArgument, "the hull box margin must be in [0, 2]");
  if (photo) VS_RETURN_IF_ERROR(photo_hull.Check());
  if (fill) VS_RETURN_IF_ERROR(plausible.Check());
  if (check_masks) VS_RETURN_IF_ERROR(mask_check.Check());
  return Status::Ok();
}

namespace {

// The dense workspace's depth maps (SESSION/dense/sparse cameras,
// stereo/depth_maps/NAME.geometric.bin), one per view, empty where there is
// none; none at all without the workspace's model.
StatusOr<std::vector<HullDepthMap>> LoadDepthMaps(const fs::path& dense, const std::vector<HullView>& views) {
  std::vector<HullDepthMap> out;
  if (!fs::exists(dense / "sparse")) return out;
  StatusOr<SparseModel> workspace = ReadSparseModel((dense / "sparse").string());
  if (!workspace.ok()) return workspace.status();
  std::map<std::string, const ModelImage*> by_name;
  for (const auto& [id, image] : workspace->images) by_name[image.name] = &image;
  out.resize(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    const auto image = by_name.find(views[v].name);
    const fs::path path = dense / "stereo" / "depth_maps" / (views[v].name + ".geometric.bin");
    if (image == by_name.end() || !fs::exists(path)) continue;
    StatusOr<cv::Mat> depth = ReadColmapArray(path.string());
    if (!depth.ok()) return depth.status();
    const CameraIntrinsics& camera = workspace->cameras.at(image->second->camera_id).intrinsics;
    if (depth->type() != CV_32FC1 || depth->cols != camera.width || depth->rows != camera.height)
      return Status(StatusCode::kCorrupt, path.string() + " is not a one-channel depth map of its camera's size " +
                                              std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                                              "; run `viewsphere dense` again");
    out[v] = {camera, image->second->cam_from_world, *depth};
  }
  return out;
}

nlohmann::json PhotoJson(const PhotoHullStats& stats, const PhotoHullOptions& options) {
  return {{"sweeps", stats.sweeps},
          {"carved", stats.carved},
          {"carved_per_sweep", stats.carved_per_sweep},
          {"surface_cells_start", stats.surface_cells_start},
          {"kept_by_silhouettes", stats.kept_by_silhouettes},
          {"volume_visual_hull", stats.volume_before},
          {"volume", stats.volume_after},
          {"max_color_stddev", options.max_color_stddev},
          {"min_views", options.min_views},
          {"seconds", stats.seconds}};
}

nlohmann::json FillJson(const PlausiblePointsStats& stats, const std::string& dense_path) {
  return {{"dense_cloud", dense_path},
          {"dense_points", stats.dense_points},
          {"views_with_depth_maps", stats.views_with_depth},
          {"shell_cells", stats.shell_cells},
          {"hole_cells", stats.hole_cells},
          {"candidates", stats.candidates},
          {"points_added", stats.plausible},
          {"jitter_moves", stats.jitter_moves},
          {"merged_points", stats.merged_points},
          {"seconds", stats.seconds}};
}

}  // namespace

StatusOr<HullSessionReport> HullSession(const std::string& session_dir, const HullSessionOptions& options,
                                        const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  auto say = [&progress](const std::string& line) {
    if (progress) progress(line);
  };
  StatusOr<SessionModel> session = LoadSessionModel(session_dir, SessionModelNeeds{2, true, "hull"});
  if (!session.ok()) return session.status();
  if (!session->volume)
    return Status(StatusCode::kNotFound, (fs::path(session_dir) / "model" / "object.json").string() +
                                             " is missing: the hull is carved inside the object volume, which the "
                                             "capture loop writes; replay or resume the session to make it");
  const ObjectVolume& volume = *session->volume;
  const fs::path dense_dir = fs::path(session_dir) / "dense";
  std::string dense_path;
  if (options.fill) {
    for (const char* name : {"cleaned.ply", "fused.ply"})
      if (fs::exists(dense_dir / name)) {
        dense_path = (dense_dir / name).string();
        break;
      }
    if (dense_path.empty())
      return Status(StatusCode::kNotFound, (dense_dir / "fused.ply").string() +
                                               " is missing: --fill adds plausible points to the dense cloud; run "
                                               "`viewsphere dense " + session_dir + "` first");
  }
  const bool need_images = options.photo || options.fill;

  std::vector<HullView> views;
  for (const auto& [id, image] : session->model.images) {
    auto mask_path = session->mask_paths.find(id);
    if (mask_path == session->mask_paths.end())
      return Status(StatusCode::kNotFound, (fs::path(session_dir) / "masks" / (image.name + ".png")).string() +
                                               " is missing: the hull needs an object mask (255 = object, 0 = "
                                               "background) of every registered shot");
    HullView view;
    view.name = image.name;
    view.camera = session->model.cameras.at(image.camera_id).intrinsics;
    view.cam_from_world = image.cam_from_world;
    view.mask = cv::imread(mask_path->second, cv::IMREAD_GRAYSCALE);
    if (view.mask.empty())
      return Status(StatusCode::kCorrupt, mask_path->second + " does not decode as an image; write the mask again");
    if (view.mask.cols != view.camera.width || view.mask.rows != view.camera.height)
      return Status(StatusCode::kInvalidArgument,
                    mask_path->second + " is " + std::to_string(view.mask.cols) + "x" + std::to_string(view.mask.rows) +
                        " but its shot is " + std::to_string(view.camera.width) + "x" +
                        std::to_string(view.camera.height) + "; masks must have their shot's size");
    if (need_images) {
      const auto image_path = session->image_paths.find(id);
      if (image_path == session->image_paths.end())
        return Status(StatusCode::kNotFound, image.name + ": the shot's image is missing; the photo hull and the "
                                                          "plausible points compare the shots' colours");
      view.image = cv::imread(image_path->second, cv::IMREAD_COLOR);
      if (view.image.empty())
        return Status(StatusCode::kCorrupt, image_path->second + " does not decode as an image; restore the shot");
      if (view.image.cols != view.camera.width || view.image.rows != view.camera.height)
        return Status(StatusCode::kInvalidArgument,
                      image_path->second + " is " + std::to_string(view.image.cols) + "x" +
                          std::to_string(view.image.rows) + " but its camera is " + std::to_string(view.camera.width) +
                          "x" + std::to_string(view.camera.height));
    }
    views.push_back(std::move(view));
  }
  say("carving " + std::to_string(views.size()) + " views to depth " + std::to_string(options.hull.max_depth) + " (" +
      std::to_string(1 << options.hull.max_depth) + " cells per axis)");

  // The carved box: the object volume's, grown by the margin; cut at the
  // support plane when known, in a frame whose z is the plane's normal (the
  // object frame may be tilted against the table by a few degrees).
  const Eigen::Vector3d size = volume.box_max - volume.box_min;
  const Eigen::Vector3d grown_lo = volume.box_min - options.box_margin * size;
  const Eigen::Vector3d grown_hi = volume.box_max + options.box_margin * size;
  std::optional<SupportPlane> support;
  Eigen::Matrix3d model_from_box = volume.model_from_object;
  if (options.cut_at_support) {
    support = ResolveSupportPlane(session_dir, volume, session->model);
    if (support) {
      const Eigen::Vector3d n = support->plane.head<3>().normalized();
      if (n.dot(volume.model_from_object.col(2)) > 0.5)  // within 60 degrees of the frame's up
        model_from_box =
            Eigen::Quaterniond::FromTwoVectors(volume.model_from_object.col(2), n).toRotationMatrix() * model_from_box;
    }
  }
  // The grown box's corners in the box frame, relative to the volume's centre.
  Eigen::Vector3d box_lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d box_hi = -box_lo;
  for (int corner = 0; corner < 8; ++corner) {
    const Eigen::Vector3d object((corner & 1) ? grown_hi.x() : grown_lo.x(), (corner & 2) ? grown_hi.y() : grown_lo.y(),
                                 (corner & 4) ? grown_hi.z() : grown_lo.z());
    const Eigen::Vector3d in_box = model_from_box.transpose() * (volume.model_from_object * object);
    box_lo = box_lo.cwiseMin(in_box);
    box_hi = box_hi.cwiseMax(in_box);
  }
  double support_z = 0.0;
  if (support) {
    const Eigen::Vector3d n = support->plane.head<3>().normalized();
    // The plane's height along n above the centre.
    support_z = SupportZFromPlane(volume, support->plane / support->plane.head<3>().norm());
    if (model_from_box.col(2).dot(n) > 1.0 - 1e-9 && support_z > box_lo.z() && support_z < box_hi.z()) {
      box_lo.z() = support_z;
      say("the hull is cut at the support plane (from " + support->source + "): nothing under the table is object");
    } else {
      say("the support plane (from " + support->source + ") is not under the object box; the hull is not cut there");
      support.reset();
    }
  } else if (options.cut_at_support) {
    say("no support plane known (object.json, `viewsphere clean`, or a table in the sparse points): the hull is "
        "not cut under the object");
  }
  HullBox box;
  box.center = volume.center + model_from_box * (0.5 * (box_lo + box_hi));
  box.model_from_box = model_from_box;
  box.half_size = 0.5 * (box_hi - box_lo);
  // A mask the other views contradict would carve away what they all see:
  // name it, and (by default) leave it out instead of letting it cut.
  std::vector<InconsistentMask> inconsistent;
  if (options.check_masks) {
    StatusOr<std::vector<MaskConsistency>> checked = CheckMaskConsistency(views, box, options.mask_check);
    if (!checked.ok()) return checked.status();
    std::vector<HullView> kept;
    for (size_t v = 0; v < views.size(); ++v) {
      const MaskConsistency& c = (*checked)[v];
      if (c.consistent) {
        kept.push_back(std::move(views[v]));
        continue;
      }
      inconsistent.push_back({c, options.drop_inconsistent_masks});
      char line[400];
      std::snprintf(line, sizeof(line),
                    "the mask of %s disagrees with the other views: it calls %.0f %% of what they all see as object "
                    "background (a wrong stroke, or the segmentation cut the object); %s",
                    c.name.c_str(), 100.0 * c.cut_fraction,
                    options.drop_inconsistent_masks ? "left out of the carve (redraw its strokes and run segment again)"
                                                    : "kept, as --keep-inconsistent-masks asks");
      say(line);
      if (!options.drop_inconsistent_masks) kept.push_back(std::move(views[v]));
    }
    views = std::move(kept);
    if (views.size() < 2)
      return Status(StatusCode::kFailedPrecondition,
                    "fewer than two masks agree with each other; check SESSION/masks/ (segment again with strokes)");
  }
  StatusOr<VisualHull> hull = CarveVisualHull(views, box, options.hull);
  if (!hull.ok()) return hull.status();
  HullSessionReport report;
  report.inconsistent_masks = std::move(inconsistent);
  report.views = static_cast<int>(views.size());
  report.stats = hull->stats();
  report.cell_size = hull->cell_size();
  if (support) {
    report.support_plane = support->plane;
    report.support_z = support_z;
    report.support_source = support->source;
  }
  report.volume = hull->Volume();
  {
    const auto& finest = report.stats.leaves_per_depth.back();
    say("carved: " + std::to_string(report.stats.cells_labelled) + " cells labelled, " +
        std::to_string(finest[static_cast<int>(HullLabel::kGray)]) + " surface cells, in " +
        std::to_string(report.stats.seconds).substr(0, 5) + " s; meshing");
  }
  std::optional<PhotoHull> photo;
  if (options.photo) {
    say("photo hull: voxel colouring of " + std::to_string(views.size()) + " views");
    StatusOr<PhotoHull> carved = CarvePhotoHull(*hull, views, options.photo_hull, progress);
    if (!carved.ok()) return carved.status();
    photo.emplace(std::move(*carved));
    report.photo = true;
    report.photo_stats = photo->stats;
    report.volume = photo->stats.volume_after;
    say("photo hull: " + std::to_string(photo->stats.carved) + " cells carved in " +
        std::to_string(photo->stats.sweeps) + " sweeps, " + std::to_string(photo->stats.seconds).substr(0, 5) + " s");
  }
  std::vector<ColorView> color_views;
  for (const auto& [id, image] : session->model.images) {
    const auto path = session->image_paths.find(id);
    if (path == session->image_paths.end()) continue;
    color_views.push_back({image.cam_from_world, session->model.cameras.at(image.camera_id).intrinsics, path->second});
  }
  // Meshes a grid, coloured from the shots as `mesh` colours its surface.
  auto mesh_grid = [&](const HullGrid& grid, MeshReport* color_report) -> StatusOr<HullMesh> {
    StatusOr<HullMesh> mesh = MeshHullGrid(grid, views, options.mesh);
    if (!mesh.ok()) return mesh.status();
    mesh->mesh->ComputeVertexNormals();  // outward: the marching cubes wind the triangles that way
    if (options.color_from_images) {
      mesh->mesh->vertex_colors_.assign(mesh->mesh->vertices_.size(), Eigen::Vector3d::Constant(0.5));
      VS_RETURN_IF_ERROR(ColorMeshFromViews(mesh->mesh.get(), color_views, MeshOptions(), color_report, progress));
    }
    return mesh;
  };
  const HullGrid visual_grid(*hull);
  const HullGrid& final_grid = photo ? photo->grid : visual_grid;
  MeshReport color_report;
  StatusOr<HullMesh> mesh = mesh_grid(final_grid, &color_report);
  if (!mesh.ok()) return mesh.status();
  report.colored_from_images = color_report.colored_from_images;
  report.color_seconds = color_report.color_seconds;
  std::optional<HullMesh> visual_mesh;
  if (photo) {
    MeshReport visual_color;
    StatusOr<HullMesh> made = mesh_grid(visual_grid, &visual_color);
    if (!made.ok()) return made.status();
    visual_mesh.emplace(std::move(*made));
  }
  report.vertices = mesh->mesh->vertices_.size();
  report.triangles = mesh->mesh->triangles_.size();
  report.watertight = mesh->watertight;
  report.mesh_seconds = mesh->seconds;

  std::optional<PlausiblePoints> filled;
  if (options.fill) {
    StatusOr<open3d::geometry::PointCloud> dense = ReadCloudPly(dense_path);
    if (!dense.ok()) return dense.status();
    StatusOr<std::vector<HullDepthMap>> depth_maps = LoadDepthMaps(dense_dir, views);
    if (!depth_maps.ok()) return depth_maps.status();
    say("plausible points: filling the holes of " + dense_path + " (" + std::to_string(dense->points_.size()) +
        " points)");
    StatusOr<PlausiblePoints> made = FillPlausiblePoints(final_grid, views, *depth_maps, *dense, options.plausible, progress);
    if (!made.ok()) return made.status();
    filled.emplace(std::move(*made));
    report.fill = true;
    report.dense_path = dense_path;
    report.filled_path = (dense_dir / "filled.ply").string();
    report.fill_stats = filled->stats;
  }

  const fs::path out_dir = fs::path(session_dir) / "hull";
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return Status(StatusCode::kIoError, "cannot create " + out_dir.string() + ": " + ec.message());
  report.mesh_path = (out_dir / "hull.ply").string();
  report.report_path = (out_dir / "hull.json").string();
  VS_RETURN_IF_ERROR(WriteMeshPly(report.mesh_path, *mesh->mesh));
  if (visual_mesh) {
    report.visual_hull_path = (out_dir / "visual_hull.ply").string();
    VS_RETURN_IF_ERROR(WriteMeshPly(report.visual_hull_path, *visual_mesh->mesh));
  }
  if (filled) VS_RETURN_IF_ERROR(WriteCloudPly(report.filled_path, *filled->merged));
  nlohmann::json leaves = nlohmann::json::array();
  for (const auto& per_label : report.stats.leaves_per_depth)
    leaves.push_back({{"white", per_label[0]}, {"black", per_label[1]}, {"gray", per_label[2]}});
  nlohmann::json j = {{"views", report.views},
                            {"max_depth", options.hull.max_depth},
                            {"cell_size", report.cell_size},
                            {"volume", report.volume},
                            {"cells_labelled", report.stats.cells_labelled},
                            {"leaves_per_depth", leaves},
                            {"carve_seconds", report.stats.seconds},
                            {"mesh", {{"vertices", report.vertices},
                                      {"triangles", report.triangles},
                                      {"watertight", report.watertight},
                                      {"seconds", report.mesh_seconds},
                                      {"colored_from_images", report.colored_from_images},
                                      {"color_seconds", report.color_seconds}}}};
  nlohmann::json masks = nlohmann::json::array();
  for (const InconsistentMask& m : report.inconsistent_masks)
    masks.push_back({{"shot", m.check.name},
                     {"cut_fraction", m.check.cut_fraction},
                     {"excess_fraction", m.check.excess_fraction},
                     {"left_out", m.left_out}});
  j["inconsistent_masks"] = masks;
  j["cut_at_support"] = report.support_source.empty()
                            ? nlohmann::json(nullptr)
                            : nlohmann::json{{"plane",
                                              {report.support_plane.x(), report.support_plane.y(),
                                               report.support_plane.z(), report.support_plane.w()}},
                                             {"height_above_centre", report.support_z},
                                             {"source", report.support_source}};
  j["photo"] = report.photo ? PhotoJson(report.photo_stats, options.photo_hull) : nlohmann::json(nullptr);
  if (visual_mesh)
    j["visual_hull"] = {{"path", "hull/visual_hull.ply"},
                        {"volume", report.photo_stats.volume_before},
                        {"triangles", visual_mesh->mesh->triangles_.size()},
                        {"watertight", visual_mesh->watertight}};
  j["fill"] = report.fill ? FillJson(report.fill_stats, report.dense_path) : nlohmann::json(nullptr);
  VS_RETURN_IF_ERROR(WriteFileDurably(report.report_path, j.dump(2) + "\n"));
  return report;
}

}  // namespace viewsphere
