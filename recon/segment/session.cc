#include "recon/segment/session.h"

#include <chrono>
#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "capture/durable_file.h"
#include "recon/segment/mask_iou.h"
#include "recon/segment/support.h"

namespace viewsphere {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

std::string Percent(double fraction) { return std::to_string(static_cast<int>(std::lround(100.0 * fraction))) + " %"; }

}  // namespace

Status SegmentSessionOptions::Check() const {
  VS_RETURN_IF_ERROR(automatic.Check());
  VS_RETURN_IF_ERROR(co_segment.Check());
  return Status::Ok();
}

StatusOr<SegmentInput> LoadSegmentInput(const std::string& session_dir) {
  StatusOr<SessionModel> session = LoadSessionModel(session_dir, SessionModelNeeds{2, true, "segment"});
  if (!session.ok()) return session.status();
  if (!session->volume)
    return Status(StatusCode::kNotFound, (fs::path(session_dir) / "model" / "object.json").string() +
                                             " is missing: the automatic guess starts from the object volume, which "
                                             "the capture loop writes; replay or resume the session to make it");
  SegmentInput input;
  input.volume = *session->volume;
  for (const auto& [id, image] : session->model.images) {
    SegmentView view;
    view.name = image.name;
    view.camera = session->model.cameras.at(image.camera_id).intrinsics;
    view.cam_from_model = image.cam_from_world;
    const std::string& path = session->image_paths.at(id);
    view.image = cv::imread(path, cv::IMREAD_COLOR);
    if (view.image.empty())
      return Status(StatusCode::kCorrupt, path + " (shot " + image.name + ") does not decode as an image; restore it");
    if (view.image.cols != view.camera.width || view.image.rows != view.camera.height)
      return Status(StatusCode::kInvalidArgument,
                    path + " is " + std::to_string(view.image.cols) + "x" + std::to_string(view.image.rows) +
                        " but its camera in the model is " + std::to_string(view.camera.width) + "x" +
                        std::to_string(view.camera.height) + "; the shots must be the registered images");
    for (const ModelPoint2D& observation : image.points2D) {
      if (observation.point3D_id == kInvalidPoint3DId) continue;
      const auto point = session->model.points3D.find(observation.point3D_id);
      if (point != session->model.points3D.end()) view.points.push_back(point->second.xyz);
    }
    input.views.push_back(std::move(view));
  }
  // The table under the object (ResolveSupportPlane: object.json, `clean`'s
  // plane, the sparse points' sheet): table points must not seed the object;
  // seen by a shot, they are its background.
  if (std::optional<SupportPlane> support = ResolveSupportPlane(session_dir, input.volume, session->model)) {
    input.support_plane = support->plane;
    if (!std::isfinite(input.volume.support_z)) input.volume.support_z = SupportZFromPlane(input.volume, support->plane);
  }
  input.session = std::move(*session);
  return input;
}

std::map<std::string, cv::Size> ShotSizes(const SegmentInput& input) {
  std::map<std::string, cv::Size> sizes;
  for (const SegmentView& view : input.views) sizes[view.name] = cv::Size(view.camera.width, view.camera.height);
  return sizes;
}

StatusOr<SegmentSessionReport> SegmentSession(const std::string& session_dir, const SegmentSessionOptions& options,
                                              const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  auto say = [&progress](const std::string& line) {
    if (progress) progress(line);
  };
  const auto start = Clock::now();
  SegmentSessionReport report;
  StatusOr<SegmentInput> input = LoadSegmentInput(session_dir);
  if (!input.ok()) return input.status();
  std::vector<Stroke> strokes;
  if (!options.strokes_path.empty()) {
    StatusOr<std::vector<Stroke>> read = ReadStrokes(options.strokes_path);
    if (!read.ok()) return read.status();
    VS_RETURN_IF_ERROR(CheckStrokes(*read, ShotSizes(*input), options.strokes_path));
    strokes = std::move(*read);
  }
  report.load_seconds = SecondsSince(start);
  report.method = options.strokes_path.empty() ? "automatic" : "co-segmentation";
  const size_t n = input->views.size();

  // The automatic guess of every shot (two rounds, AutoSegmentShots).
  const auto auto_start = Clock::now();
  say("automatic guess of " + std::to_string(n) + " shots (GrabCut in the widened box, the carve, GrabCut again)");
  StatusOr<AutoSegmentResult> guess =
      AutoSegmentShots(input->views, input->volume, input->support_plane, options.automatic);
  if (!guess.ok()) return guess.status();
  report.guess_volume = guess->volume;
  report.box_from_masks = guess->box_from_masks;
  say(guess->box_from_masks ? "the first masks agree on a box of " + std::to_string(guess->carved_voxels) +
                                  " voxels: the second round segmented in it"
                            : std::string("the first masks agree on nothing: object.json's box stays"));
  std::vector<cv::Mat> masks = std::move(guess->masks);
  for (size_t v = 0; v < n; ++v) {
    const SegmentView& view = input->views[v];
    const AutoSegmentStats& stats = guess->shots[v];
    SegmentShotReport shot;
    shot.name = view.name;
    shot.auto_object_fraction = ObjectFraction(masks[v]);
    shot.object_fraction = shot.auto_object_fraction;
    shot.seed_points = stats.seed_points;
    shot.auto_seconds = stats.seconds;
    for (const Stroke& stroke : strokes) shot.strokes += stroke.image == view.name;
    say("shot " + std::to_string(v + 1) + "/" + std::to_string(n) + " " + view.name + ": automatic guess " +
        Percent(shot.auto_object_fraction) + " object, " + std::to_string(stats.seed_points) + " sparse points" +
        (stats.box_seen ? "" : " (the object box is not in view: all background)") + " (" +
        std::to_string(stats.seconds).substr(0, 4) + " s)");
    report.shots.push_back(shot);
  }
  report.auto_seconds = SecondsSince(auto_start);

  if (!options.strokes_path.empty()) {
    for (const Stroke& stroke : strokes) (stroke.label == StrokeLabel::kObject ? report.object_strokes : report.background_strokes)++;
    report.strokes = static_cast<int>(strokes.size());
    for (const SegmentShotReport& shot : report.shots) report.stroked_shots += shot.strokes > 0;
    say("co-segmenting " + std::to_string(n) + " shots with " + std::to_string(report.strokes) + " strokes on " +
        std::to_string(report.stroked_shots) + " shots");
    StatusOr<CoSegmentation> prepared = CoSegmentation::Prepare(input->views, masks, options.co_segment, progress);
    if (!prepared.ok()) return prepared.status();
    report.superpixel_seconds = prepared->prepare_seconds();
    StatusOr<CoSegmentResult> result = prepared->Segment(strokes, progress);
    if (!result.ok()) return result.status();
    report.model_seconds = result->model_seconds;
    report.cut_seconds = result->cut_seconds;
    for (size_t v = 0; v < n; ++v) {
      report.shots[v].object_fraction = result->shots[v].object_fraction;
      report.shots[v].stroked_superpixels = result->shots[v].stroked_object + result->shots[v].stroked_background;
      report.shots[v].cut_seconds = result->shots[v].cut_seconds;
    }
    masks = std::move(result->masks);
  }

  // Every mask is computed: now replace the old ones, each durably.
  const auto write_start = Clock::now();
  const fs::path mask_dir = fs::path(session_dir) / "masks";
  for (size_t v = 0; v < n; ++v) {
    const fs::path path = mask_dir / (input->views[v].name + ".png");
    std::error_code ec;
    fs::create_directories(path.parent_path(), ec);
    if (ec) return Status(StatusCode::kIoError, "cannot create " + path.parent_path().string() + ": " + ec.message());
    VS_RETURN_IF_ERROR(WriteImageDurably(path.string(), masks[v]));
    report.shots[v].mask_path = path.string();
  }
  report.write_seconds = SecondsSince(write_start);
  report.total_seconds = SecondsSince(start);

  nlohmann::json shots = nlohmann::json::array();
  for (const SegmentShotReport& shot : report.shots)
    shots.push_back({{"image", shot.name},
                     {"mask", fs::path(shot.mask_path).filename().string()},
                     {"object_fraction", shot.object_fraction},
                     {"auto_object_fraction", shot.auto_object_fraction},
                     {"seed_points", shot.seed_points},
                     {"strokes", shot.strokes},
                     {"stroked_superpixels", shot.stroked_superpixels},
                     {"auto_seconds", shot.auto_seconds},
                     {"cut_seconds", shot.cut_seconds}});
  nlohmann::json j = {{"method", report.method},
                      {"shots", shots},
                      {"strokes",
                       {{"file", options.strokes_path},
                        {"count", report.strokes},
                        {"object", report.object_strokes},
                        {"background", report.background_strokes},
                        {"shots", report.stroked_shots}}},
                      {"automatic",
                       {{"box_from_masks", report.box_from_masks},
                        {"box_min", {report.guess_volume.box_min.x(), report.guess_volume.box_min.y(),
                                     report.guess_volume.box_min.z()}},
                        {"box_max", {report.guess_volume.box_max.x(), report.guess_volume.box_max.y(),
                                     report.guess_volume.box_max.z()}}}},
                      {"options",
                       {{"grabcut_iterations", options.automatic.iterations},
                        {"box_margin", options.automatic.box_margin},
                        {"superpixel_size", options.co_segment.superpixel_size},
                        {"gmm_components", options.co_segment.gmm_components},
                        {"prior_weight", options.co_segment.prior_weight},
                        {"smoothness", options.co_segment.smoothness}}},
                      {"seconds",
                       {{"load", report.load_seconds},
                        {"automatic", report.auto_seconds},
                        {"superpixels", report.superpixel_seconds},
                        {"colour_model", report.model_seconds},
                        {"cuts", report.cut_seconds},
                        {"write", report.write_seconds},
                        {"total", report.total_seconds}}}};
  report.report_path = (mask_dir / "segment.json").string();
  VS_RETURN_IF_ERROR(WriteFileDurably(report.report_path, j.dump(2) + "\n"));
  return report;
}

}  // namespace viewsphere
