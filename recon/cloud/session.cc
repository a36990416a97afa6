#include "recon/cloud/session.h"

#include <algorithm>
#include <filesystem>
#include <memory>
#include <optional>
#include <variant>

#include <open3d/geometry/PointCloud.h>
#include <opencv2/imgcodecs.hpp>

#include "recon/cloud/ply.h"
#include "recon/sfm/colmap_model.h"
#include "recon/sfm/object_volume.h"

namespace viewsphere {
namespace fs = std::filesystem;

Status CleanSessionOptions::Check() const {
  VS_RETURN_IF_ERROR(automatic.Check());
  if (min_output_points < 1) return Status(StatusCode::kInvalidArgument, "clean: min_output_points must be >= 1");
  return Status::Ok();
}

StatusOr<SessionMasks> ReadSessionMasks(const std::string& session_dir, const SparseModel& model) {
  SessionMasks masks;
  const fs::path dir = fs::path(session_dir) / "masks";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return masks;
  for (const auto& [id, image] : model.images) {
    const fs::path path = dir / (image.name + ".png");
    if (!fs::is_regular_file(path, ec)) continue;
    ImageMask mask;
    mask.path = path.string();
    mask.mask = cv::imread(mask.path, cv::IMREAD_GRAYSCALE);
    if (mask.mask.empty()) {
      return Status(StatusCode::kCorrupt, mask.path +
                                              " does not decode as an image; run `viewsphere segment " + session_dir +
                                              "` again (or delete the mask)");
    }
    masks.emplace(image.name, std::move(mask));
  }
  return masks;
}

StatusOr<CleanSessionReport> CleanSession(const std::string& session_dir, const CleanSessionOptions& options,
                                          const std::function<void(const std::string&)>& progress) {
  VS_RETURN_IF_ERROR(options.Check());
  CleanSessionReport report;
  const fs::path session(session_dir);
  report.input_path = (session / "dense" / "fused.ply").string();
  report.output_path = (session / "dense" / "cleaned.ply").string();
  report.edits_path = (session / "dense" / "clean_edits.json").string();
  std::error_code ec;
  if (!fs::is_directory(session, ec)) return Status(StatusCode::kNotFound, "session " + session_dir + " does not exist");
  if (!fs::exists(report.input_path, ec)) {
    return Status(StatusCode::kNotFound,
                  report.input_path + " does not exist; run `viewsphere dense " + session_dir + "` first");
  }

  // The edit list first: a typo should not cost a cloud load.
  std::vector<CloudEdit> edits;
  if (options.edits_path.empty()) {
    edits.push_back(AutomaticEdit{options.automatic});
  } else {
    StatusOr<std::vector<CloudEdit>> read = ReadEditList(options.edits_path);
    if (!read.ok()) return read.status();
    edits = std::move(*read);
  }

  StatusOr<open3d::geometry::PointCloud> cloud = ReadCloudPly(report.input_path);
  if (!cloud.ok()) return cloud.status();
  report.input_points = cloud->points_.size();
  if (cloud->points_.empty()) {
    return Status(StatusCode::kFailedPrecondition,
                  report.input_path + " holds no points; rerun `viewsphere dense` (check its view count and masks)");
  }
  if (progress) progress("read " + std::to_string(report.input_points) + " points from " + report.input_path);

  // Volume and model are optional: only the crop/plane choice and polygon edits need them.
  std::optional<ObjectVolume> volume;
  const std::string volume_path = (session / "model" / "object.json").string();
  if (fs::exists(volume_path, ec)) {
    StatusOr<ObjectVolume> read = ReadObjectVolume(volume_path);
    if (!read.ok()) return read.status();
    volume = *read;
  }
  std::optional<SparseModel> model;
  const fs::path model_dir = session / "model";
  if (fs::exists(model_dir / "images.bin", ec) || fs::exists(model_dir / "images.txt", ec)) {
    StatusOr<SparseModel> read = ReadSparseModel(model_dir.string());
    if (!read.ok()) return read.status();
    model = std::move(*read);
  }

  // The masks: first of all without an edit list (background out before the
  // statistics of the automatic cleanup), and for a list's keep_masks edits.
  const bool automatic_run = options.edits_path.empty();
  const bool list_uses_masks = std::any_of(edits.begin(), edits.end(), [](const CloudEdit& edit) {
    return std::holds_alternative<MaskEdit>(edit);
  });
  SessionMasks masks;
  if (model && ((automatic_run && options.use_masks) || list_uses_masks)) {
    StatusOr<SessionMasks> read = ReadSessionMasks(session_dir, *model);
    if (!read.ok()) {
      return Status(read.status().code(), read.status().message() +
                                              (automatic_run ? "; `viewsphere clean --no-masks` cleans without masks"
                                                             : ""));
    }
    masks = std::move(*read);
    if (automatic_run && !masks.empty()) edits.insert(edits.begin(), MaskEdit{});
    if (progress && !masks.empty()) {
      progress("using " + std::to_string(masks.size()) + " object masks of " +
               std::to_string(model->images.size()) + " model images from " + (session / "masks").string());
    }
  }

  EditContext context;
  context.model = model ? &*model : nullptr;
  context.volume = volume ? &*volume : nullptr;
  context.masks = masks.empty() ? nullptr : &masks;
  context.progress = progress;
  CloudEditor editor(std::make_shared<open3d::geometry::PointCloud>(std::move(*cloud)));
  for (size_t i = 0; i < edits.size(); ++i) {
    const std::string name = EditName(edits[i]);
    StatusOr<size_t> removed = editor.Apply(edits[i], context);
    if (!removed.ok()) {
      return Status(removed.status().code(), "edit " + std::to_string(i) + " (" + name + "): " +
                                                 removed.status().message() + "; " + report.output_path +
                                                 " was not changed");
    }
    for (const auto& [stage, count] : editor.applied().back().stages) report.removed.emplace_back(name + "/" + stage, count);
    report.removed.emplace_back(name, *removed);
    if (progress) {
      progress("edit " + std::to_string(i) + " " + name + ": removed " + std::to_string(*removed) + " points, " +
               std::to_string(editor.num_points()) + " left");
    }
  }
  report.output_points = editor.num_points();
  if (report.output_points < static_cast<size_t>(options.min_output_points)) {
    return Status(StatusCode::kFailedPrecondition,
                  "cleanup left " + std::to_string(report.output_points) + " of " + std::to_string(report.input_points) +
                      " points (fewer than " + std::to_string(options.min_output_points) + "); " + report.output_path +
                      " was not written; check SESSION/model/object.json or relax the options");
  }
  VS_RETURN_IF_ERROR(WriteCloudPly(report.output_path, *editor.Result()));
  VS_RETURN_IF_ERROR(WriteEditList(report.edits_path, editor.Edits()));
  // The table the automatic cleanup found: measure's height is taken from it.
  std::optional<Eigen::Vector4d> plane;
  for (const AppliedEdit& applied : editor.applied())
    if (applied.support_plane) plane = applied.support_plane;
  const std::string plane_path = (session / "dense" / "support_plane.json").string();
  if (plane) {
    VS_RETURN_IF_ERROR(WriteSupportPlane(plane_path, *plane));
  } else {
    fs::remove(plane_path, ec);
  }
  return report;
}

}  // namespace viewsphere
