#include "ui/gui/report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/durable_file.h"
#include "capture/session_store.h"
#include "capture/stats.h"
#include "guidance/capture_loop.h"
#include "recon/cloud/ply.h"
#include "recon/sfm/session_model.h"
#include "ui/gui/figures.h"
#include "ui/gui/widgets.h"
#include "ui/gui/scene_renderer.h"
#include "ui/session/session_loop.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;

std::string Html(std::string_view text) {
  const std::string utf8 = EscapeNonUtf8(text);
  std::string out;
  out.reserve(utf8.size());
  for (char c : utf8) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}


// The object frame the pictures of the model are drawn in: the session's
// object volume when it has one, else guidance's frame.
struct DrawingFrame {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_frame = Eigen::Matrix3d::Identity();
  double object_radius = 1.0;  // model units
};

// The surface the model pictures show, best first.
struct ModelSurface {
  std::string label;
  Scene scene;
};

std::optional<ModelSurface> LoadSurface(const fs::path& session, size_t max_points, std::vector<std::string>* notes) {
  std::error_code ec;
  for (const char* mesh_file : {"mesh/mesh.ply"}) {
    const fs::path path = session / mesh_file;
    if (!fs::is_regular_file(path, ec)) continue;
    StatusOr<open3d::geometry::TriangleMesh> mesh = ReadMeshPly(path.string());
    if (mesh.ok() && !mesh->triangles_.empty()) return ModelSurface{mesh_file, MeshScene(*mesh)};
    notes->push_back(std::string(mesh_file) + " not drawn: " +
                     (mesh.ok() ? std::string("it has no triangles") : mesh.status().message()));
  }
  for (const char* cloud_file : {"dense/cleaned.ply", "dense/fused.ply"}) {
    const fs::path path = session / cloud_file;
    if (!fs::is_regular_file(path, ec)) continue;
    StatusOr<open3d::geometry::PointCloud> cloud = ReadCloudPly(path.string());
    if (cloud.ok() && !cloud->points_.empty()) return ModelSurface{cloud_file, CloudScene(*cloud, max_points)};
    notes->push_back(std::string(cloud_file) + " not drawn: " +
                     (cloud.ok() ? std::string("it has no points") : cloud.status().message()));
  }
  const fs::path hull = session / "hull/hull.ply";
  if (fs::is_regular_file(hull, ec)) {
    StatusOr<open3d::geometry::TriangleMesh> mesh = ReadMeshPly(hull.string());
    if (mesh.ok() && !mesh->triangles_.empty()) return ModelSurface{"hull/hull.ply", MeshScene(*mesh)};
    notes->push_back("hull/hull.ply not drawn: " +
                     (mesh.ok() ? std::string("it has no triangles") : mesh.status().message()));
  }
  return std::nullopt;
}

std::string SizeSection(const fs::path& session, bool* measured) {
  *measured = false;
  const fs::path path = session / "measure.json";
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return "<p>Not measured yet: run <code>viewsphere measure " +
                                              Html(session.string()) + "</code>.</p>\n";
  nlohmann::json j;
  try {
    std::ifstream in(path);
    in >> j;
  } catch (const std::exception& e) {
    return "<p class=bad>measure.json could not be read (" + Html(e.what()) +
           "): run <code>viewsphere measure</code> again.</p>\n";
  }
  std::ostringstream html;
  try {
    const nlohmann::json dims = j.value("dimensions_mm", nlohmann::json::object());
    const nlohmann::json sigma = j.value("dimensions_uncertainty_mm", nlohmann::json::object());
    const bool metric = dims.is_object() && dims.value("height", nlohmann::json()).is_number();
    html << "<table><tr><th></th><th>height</th><th>width</th><th>depth</th></tr>\n";
    if (metric) {
      html << "<tr><th>mm</th>";
      for (const char* axis : {"height", "width", "depth"}) {
        html << "<td>" << Fixed(dims.value(axis, 0.0), 1);
        if (sigma.is_object() && sigma.value(axis, nlohmann::json()).is_number())
          html << " &plusmn; " << Fixed(sigma.value(axis, 0.0), 1);
        html << "</td>";
      }
      html << "</tr>\n";
    }
    const nlohmann::json units = j.value("dimensions_units", nlohmann::json::object());
    if (units.is_object()) {
      html << "<tr><th>model units</th>";
      for (const char* axis : {"height", "width", "depth"})
        html << "<td>" << (units.value(axis, nlohmann::json()).is_number() ? Fixed(units.value(axis, 0.0), 4) : "?")
             << "</td>";
      html << "</tr>\n";
    }
    html << "</table>\n<p>Scale from <b>" << Html(j.value("scale_source", std::string("none"))) << "</b>";
    if (!metric) html << " (no metric scale: give a marker or a reference length to <code>viewsphere measure</code>)";
    html << "; measured on <b>" << Html(j.value("points_source", std::string("?"))) << "</b>.</p>\n";
    *measured = true;
  } catch (const std::exception& e) {
    return "<p class=bad>measure.json is not what `viewsphere measure` writes (" + Html(e.what()) +
           "): run it again.</p>\n";
  }
  return html.str();
}

}  // namespace

Status ReportOptions::Check() const {
  if (image_width < 64 || image_height < 64 || image_width > 4096 || image_height > 4096)
    return Status(StatusCode::kInvalidArgument, "report pictures must be 64 to 4096 pixels a side");
  if (thumbnail_px < 16 || thumbnail_px > 2048)
    return Status(StatusCode::kInvalidArgument, "report thumbnails must be 16 to 2048 pixels");
  if (max_cloud_points < 1) return Status(StatusCode::kInvalidArgument, "report max_cloud_points must be >= 1");
  return guidance.Check();
}

StatusOr<ReportResult> WriteSessionReport(const std::string& session_dir, const ReportOptions& options,
                                          GlContext* context,
                                          const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  auto say = [&progress](const std::string& line) {
    if (progress) progress(line);
  };
  const fs::path session(session_dir);
  const SessionSnapshot snapshot = VerifySession(session_dir);
  if (Status status = snapshot.status(); !status.ok())
    return Status(status.code(), status.message() + " (report of " + session_dir + ")");

  ReportResult result;
  result.shots = static_cast<int>(snapshot.shots.size());
  for (const ShotRecord& shot : snapshot.shots) {
    result.registered += shot.status == ShotStatus::kRegistered ? 1 : 0;
    result.rejected += shot.status == ShotStatus::kRejected ? 1 : 0;
    result.failed += shot.status == ShotStatus::kFailed ? 1 : 0;
    result.unprocessed += shot.status == ShotStatus::kCaptured ? 1 : 0;
    result.removed += shot.status == ShotStatus::kRemoved ? 1 : 0;
  }

  std::vector<std::string> notes;
  std::optional<SessionModel> model;
  SessionModelNeeds needs;
  needs.min_images = 1;
  needs.supported_cameras = false;  // nothing is undistorted here
  needs.step = "report";
  StatusOr<SessionModel> loaded = LoadSessionModel(session_dir, needs);
  if (loaded.ok()) {
    model = std::move(*loaded);
  } else if (loaded.status().code() == StatusCode::kNotFound ||
             loaded.status().code() == StatusCode::kFailedPrecondition) {
    notes.push_back("no model: " + loaded.status().message());
  } else {
    return loaded.status();
  }
  result.has_model = model.has_value();

  const fs::path figures_dir = session / "report";
  std::error_code ec;
  fs::create_directories(figures_dir / "shots", ec);
  if (ec) return Status(StatusCode::kIoError, (figures_dir / "shots").string() + ": " + ec.message());

  StatusOr<std::unique_ptr<SceneRenderer>> renderer = SceneRenderer::Create(context);
  VS_RETURN_IF_ERROR(renderer.status());
  auto draw = [&](const std::string& file, const std::string& title, const Scene& scene, const ViewCamera& view,
                  const SceneRenderOptions& render) -> Status {
    StatusOr<cv::Mat> image = (*renderer)->Render(scene, view, render);
    VS_RETURN_IF_ERROR(image.status());
    VS_RETURN_IF_ERROR(WriteImageDurably((session / file).string(), *image));
    result.figures.push_back({file, title, view});
    say("drew " + file);
    return Status::Ok();
  };
  SceneRenderOptions render;

  // Coverage: guidance's analysis of the model, shots in capture order.
  std::vector<image_id_t> capture_order;
  DrawingFrame frame;
  if (model) {
    std::map<std::string, image_id_t> id_by_name;
    for (const auto& [id, image] : model->model.images) id_by_name[image.name] = id;
    for (const ShotRecord& shot : snapshot.shots)
      for (const std::string& name : {fs::path(shot.file).filename().string(), shot.source_name}) {
        auto it = id_by_name.find(name);
        if (name.empty() || it == id_by_name.end()) continue;
        capture_order.push_back(it->second);
        id_by_name.erase(it);
        break;
      }
    for (const auto& [name, id] : id_by_name) capture_order.push_back(id);  // images no shot names
    const ReconstructionView view = MakeReconstructionView(model->model, capture_order);
    GuidanceState state;
    // The session's own rule: silhouette coverage when it was captured with it.
    GuidanceOptions guidance = options.guidance;
    const nlohmann::json app = snapshot.header.options.value("app", nlohmann::json::object());
    if (app.is_object() && app.value("silhouettes", false)) guidance.UseSilhouettes();
    result.coverage = Analyze(view, guidance, &state);
    result.has_coverage = result.coverage.has_frame;
    if (!result.has_coverage) notes.push_back("no coverage yet: " + result.coverage.frame_status.message());

    if (model->volume) {
      frame.center = model->volume->center;
      frame.world_from_frame = model->volume->model_from_object;
      // The box has a margin around the object: frame a little less than its half diagonal.
      frame.object_radius = 0.4 * (model->volume->box_max - model->volume->box_min).norm();
    } else if (result.has_coverage) {
      frame.center = result.coverage.frame.center;
      frame.world_from_frame = result.coverage.frame.sfm_from_object;
      frame.object_radius = result.coverage.frame.radius;
    } else {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (const auto& [id, image] : model->model.images) sum += CameraCenter(image.cam_from_world);
      frame.center = sum / std::max<size_t>(1, model->model.images.size());
    }
  }

  if (result.has_coverage) {
    const Icosahedron icosahedron;
    IcosahedronFigure figure;
    figure.faces = result.coverage.faces;
    if (result.coverage.current >= 0 && result.coverage.current < static_cast<int>(result.coverage.shots.size()))
      figure.camera_direction = DirectionOf(result.coverage.shots[result.coverage.current].pose);
    if (result.coverage.hint.has_target) figure.target_direction = DirectionOf(result.coverage.hint.target);
    const Scene scene = IcosahedronScene(icosahedron, figure);
    for (const auto& [file, azimuth] : {std::pair<std::string, double>{"report/coverage_front.png", 30.0},
                                        std::pair<std::string, double>{"report/coverage_back.png", 210.0}})
      VS_RETURN_IF_ERROR(draw(file, "certainty, azimuth " + Fixed(azimuth, 0) + "°", scene,
                              ViewCamera::Orbit(Eigen::Vector3d::Zero(), 1.5, Eigen::Matrix3d::Identity(), azimuth,
                                                30.0, options.image_width, options.image_height),
                              render));
  }

  if (model && !model->model.images.empty()) {
    std::vector<Eigen::Vector3d> points;
    std::vector<Eigen::Vector3f> colors;
    for (const auto& [id, point] : model->model.points3D) {
      points.push_back(point.xyz);
      colors.push_back(Eigen::Vector3f(static_cast<float>(point.rgb[0]), static_cast<float>(point.rgb[1]),
                                        static_cast<float>(point.rgb[2])) / 255.0f);
    }
    std::vector<FigureCamera> cameras;
    std::vector<double> distances;
    for (const auto& [id, image] : model->model.images) {
      FigureCamera camera;
      camera.cam_from_world = image.cam_from_world;
      auto intrinsics = model->model.cameras.find(image.camera_id);
      if (intrinsics != model->model.cameras.end() && intrinsics->second.intrinsics.height > 0) {
        const CameraIntrinsics& k = intrinsics->second.intrinsics;
        camera.width_over_height = static_cast<double>(k.width) / k.height;
        camera.focal_over_height = k.fy() / k.height;
      }
      cameras.push_back(camera);
      distances.push_back((CameraCenter(image.cam_from_world) - frame.center).norm());
    }
    const double ring_radius = std::max(*std::max_element(distances.begin(), distances.end()), 1e-9);
    Scene scene = CamerasScene(points, colors, cameras, 0.12 * Quantile(distances, 0.5));
    scene.point_size_px = 2.0f;
    VS_RETURN_IF_ERROR(draw("report/cameras_side.png", "cameras and sparse points, from the side", scene,
                            ViewCamera::Orbit(frame.center, 1.05 * ring_radius, frame.world_from_frame, -60.0, 25.0,
                                              options.image_width, options.image_height),
                            render));
    VS_RETURN_IF_ERROR(draw("report/cameras_top.png", "cameras and sparse points, from above", scene,
                            ViewCamera::Orbit(frame.center, 1.05 * ring_radius, frame.world_from_frame, 0.0, 90.0,
                                              options.image_width, options.image_height),
                            render));

    std::optional<ModelSurface> surface = LoadSurface(session, options.max_cloud_points, &notes);
    if (!surface) surface = ModelSurface{"sparse model", CamerasScene(points, colors, {}, 0.0)};
    surface->scene.point_size_px = 2.0f;
    result.model_surface = surface->label;
    const double radius = std::max(frame.object_radius, 1e-9);
    for (const auto& [file, azimuth] : {std::pair<std::string, double>{"report/model_front.png", 30.0},
                                        std::pair<std::string, double>{"report/model_back.png", 210.0}})
      VS_RETURN_IF_ERROR(draw(file, surface->label + ", azimuth " + Fixed(azimuth, 0) + "°", surface->scene,
                              ViewCamera::Orbit(frame.center, radius, frame.world_from_frame, azimuth, 20.0,
                                                options.image_width, options.image_height),
                              render));
  }

  // Shots that did not make it, with a thumbnail each.
  std::ostringstream shots_html;
  int listed = 0;
  for (const ShotRecord& shot : snapshot.shots) {
    if (shot.status != ShotStatus::kRejected && shot.status != ShotStatus::kFailed && shot.status != ShotStatus::kRemoved)
      continue;
    ++listed;
    std::string thumbnail;
    cv::Mat image = cv::imread((session / shot.file).string(), cv::IMREAD_COLOR);
    if (!image.empty()) {
      const double scale = static_cast<double>(options.thumbnail_px) / std::max(image.cols, image.rows);
      cv::Mat small;
      cv::resize(image, small, cv::Size(), std::min(1.0, scale), std::min(1.0, scale), cv::INTER_AREA);
      thumbnail = "report/shots/" + std::to_string(shot.id) + ".jpg";
      VS_RETURN_IF_ERROR(WriteImageDurably((session / thumbnail).string(), small));
    }
    shots_html << "<tr><td>" << shot.id << "</td><td>"
               << (thumbnail.empty() ? "(unreadable)" : "<img src=\"" + thumbnail + "\">") << "</td><td>"
               << Html(shot.source_name.empty() ? shot.file : shot.source_name) << "</td><td class=bad>"
               << ShotStatusName(shot.status) << "</td><td>" << Html(shot.reason) << "</td></tr>\n";
  }

  // The page.
  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>viewsphere report: "
       << Html(session.filename().string()) << "</title>\n<style>body{font-family:sans-serif;margin:2em;max-width:"
       << 2 * options.image_width + 40
       << "px}img{max-width:100%}figure{display:inline-block;margin:0.5em}td,th{padding:0.2em 0.8em;text-align:left}"
          ".bad{color:#b00}</style></head><body>\n";
  html << "<h1>viewsphere report: " << Html(session_dir) << "</h1>\n";
  html << "<p>Created " << Html(snapshot.header.created) << ", camera <code>" << Html(snapshot.header.camera.uri)
       << "</code>";
  if (snapshot.header.intrinsics)
    html << ", intrinsics " << Html(snapshot.header.intrinsics->model) << " "
         << Html(snapshot.header.intrinsics->ParamsString()) << " (" << Html(snapshot.header.intrinsics->source) << ")";
  html << ".</p>\n<p><b>" << result.shots << "</b> shots: " << result.registered << " registered, "
       << result.rejected << " rejected, " << result.failed << " failed, " << result.unprocessed
       << " not reconstructed yet" << (result.removed > 0 ? ", " + std::to_string(result.removed) + " removed by the person" : "")
       << ".";
  if (model)
    html << " Model: " << model->model.images.size() << " images, " << model->model.points3D.size() << " points.";
  html << "</p>\n";
  for (const SessionProblem& problem : snapshot.problems) html << "<p class=bad>" << Html(problem.message) << "</p>\n";

  html << "<h2>Coverage</h2>\n";
  if (result.has_coverage) {
    html << "<p>" << Html(DescribeCoverage(result.coverage, options.guidance.hints)) << ". "
         << Html(result.coverage.verdict.message) << "</p>\n<p>Faces: green = covered, red = still to visit, grey = "
         << "facing the table; blue marker = the last shot, magenta = the next hint"
         << (result.coverage.hint.has_target ? " (" + Html(result.coverage.hint.message) + ")" : "")
         << ".</p>\n";
  }
  auto figures_of = [&](const std::string& prefix) {
    for (const ReportFigure& figure : result.figures)
      if (figure.file.rfind(prefix, 0) == 0)
        html << "<figure><img src=\"" << figure.file << "\"><figcaption>" << Html(figure.title)
             << "</figcaption></figure>\n";
  };
  figures_of("report/coverage_");
  html << "<h2>Cameras around the object</h2>\n";
  figures_of("report/cameras_");
  html << "<h2>Model</h2>\n";
  figures_of("report/model_");
  html << "<h2>Size</h2>\n" << SizeSection(session, &result.measured);
  html << "<h2>Shots rejected or failed (" << listed << ")</h2>\n";
  if (listed > 0)
    html << "<table><tr><th>shot</th><th></th><th>file</th><th>status</th><th>why, and what to do</th></tr>\n"
         << shots_html.str() << "</table>\n";
  else
    html << "<p>None.</p>\n";
  if (!notes.empty()) {
    html << "<h2>Notes</h2>\n<ul>\n";
    for (const std::string& note : notes) html << "<li>" << Html(note) << "</li>\n";
    html << "</ul>\n";
  }
  html << "</body></html>\n";
  const fs::path html_path = session / "report.html";
  VS_RETURN_IF_ERROR(WriteFileDurably(html_path.string(), std::string_view(html.str())));
  result.html_path = html_path.string();
  return result;
}

}  // namespace viewsphere
