#include "recon/hull/session.h"

#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>

#include "capture/durable_file.h"
#include "recon/cloud/ply.h"
#include "recon/cloud/surface_mesh.h"
#include "recon/sfm/session_model.h"

namespace viewsphere {
namespace fs = std::filesystem;

Status HullSessionOptions::Check() const {
  VS_RETURN_IF_ERROR(hull.Check());
  VS_RETURN_IF_ERROR(mesh.Check());
  if (!(box_margin >= 0.0 && box_margin <= 2.0))
    return Status(StatusCode::kInvalidArgument, "the hull box margin must be in [0, 2]");
  return Status::Ok();
}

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
    views.push_back(std::move(view));
  }
  say("carving " + std::to_string(views.size()) + " views to depth " + std::to_string(options.hull.max_depth) + " (" +
      std::to_string(1 << options.hull.max_depth) + " cells per axis)");

  HullBox box;
  const Eigen::Vector3d size = volume.box_max - volume.box_min;
  box.center = volume.ToModel(0.5 * (volume.box_min + volume.box_max));
  box.model_from_box = volume.model_from_object;
  box.half_size = 0.5 * size * (1.0 + 2.0 * options.box_margin);
  StatusOr<VisualHull> hull = CarveVisualHull(views, box, options.hull);
  if (!hull.ok()) return hull.status();
  HullSessionReport report;
  report.views = static_cast<int>(views.size());
  report.stats = hull->stats();
  report.cell_size = hull->cell_size();
  report.volume = hull->Volume();
  {
    const auto& finest = report.stats.leaves_per_depth.back();
    say("carved: " + std::to_string(report.stats.cells_labelled) + " cells labelled, " +
        std::to_string(finest[static_cast<int>(HullLabel::kGray)]) + " surface cells, in " +
        std::to_string(report.stats.seconds).substr(0, 5) + " s; meshing");
  }
  StatusOr<HullMesh> mesh = MeshVisualHull(*hull, views, options.mesh);
  if (!mesh.ok()) return mesh.status();
  mesh->mesh->ComputeVertexNormals();  // outward: the marching cubes wind the triangles that way
  if (options.color_from_images) {
    std::vector<ColorView> color_views;
    for (const auto& [id, image] : session->model.images) {
      const auto path = session->image_paths.find(id);
      if (path == session->image_paths.end()) continue;
      color_views.push_back({image.cam_from_world, session->model.cameras.at(image.camera_id).intrinsics, path->second});
    }
    mesh->mesh->vertex_colors_.assign(mesh->mesh->vertices_.size(), Eigen::Vector3d::Constant(0.5));
    MeshReport color_report;
    VS_RETURN_IF_ERROR(ColorMeshFromViews(mesh->mesh.get(), color_views, MeshOptions(), &color_report, progress));
    report.colored_from_images = color_report.colored_from_images;
    report.color_seconds = color_report.color_seconds;
  }
  report.vertices = mesh->mesh->vertices_.size();
  report.triangles = mesh->mesh->triangles_.size();
  report.watertight = mesh->watertight;
  report.mesh_seconds = mesh->seconds;

  const fs::path out_dir = fs::path(session_dir) / "hull";
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return Status(StatusCode::kIoError, "cannot create " + out_dir.string() + ": " + ec.message());
  report.mesh_path = (out_dir / "hull.ply").string();
  report.report_path = (out_dir / "hull.json").string();
  VS_RETURN_IF_ERROR(WriteMeshPly(report.mesh_path, *mesh->mesh));
  nlohmann::json leaves = nlohmann::json::array();
  for (const auto& per_label : report.stats.leaves_per_depth)
    leaves.push_back({{"white", per_label[0]}, {"black", per_label[1]}, {"gray", per_label[2]}});
  const nlohmann::json j = {{"views", report.views},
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
  VS_RETURN_IF_ERROR(WriteFileDurably(report.report_path, j.dump(2) + "\n"));
  return report;
}

}  // namespace viewsphere
