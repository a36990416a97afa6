#include "recon/sfm/session_model.h"

#include <filesystem>

#include "capture/session_store.h"

namespace viewsphere {
namespace fs = std::filesystem;

namespace {

// Shot files by source name, from the manifest (empty without one).
std::map<std::string, std::string> ShotsBySourceName(const std::string& session_dir) {
  std::map<std::string, std::string> by_source;
  std::error_code ec;
  if (!fs::is_regular_file(fs::path(session_dir) / "session.json", ec)) return by_source;
  const SessionSnapshot snapshot = VerifySession(session_dir);
  for (const ShotRecord& shot : snapshot.shots)
    if (!shot.source_name.empty()) by_source[shot.source_name] = (fs::path(session_dir) / shot.file).string();
  return by_source;
}

StatusOr<std::string> FindImage(const std::string& session_dir, const std::string& name,
                                const std::map<std::string, std::string>& by_source) {
  const fs::path dir(session_dir);
  std::error_code ec;
  if (fs::is_regular_file(dir / "shots" / name, ec)) return (dir / "shots" / name).string();
  if (auto it = by_source.find(name); it != by_source.end() && fs::is_regular_file(it->second, ec)) return it->second;
  if (fs::is_regular_file(dir / "images" / name, ec)) return (dir / "images" / name).string();
  return Status(StatusCode::kNotFound, session_dir + ": model image '" + name +
                                           "' is neither in shots/, in the session manifest, nor in images/");
}

}  // namespace

StatusOr<std::string> ResolveSessionImage(const std::string& session_dir, const std::string& name) {
  return FindImage(session_dir, name, ShotsBySourceName(session_dir));
}

Status CheckSessionCameras(const SessionModel& session, const std::string& step) {
  std::error_code ec;
  const fs::path model(session.model_dir);
  // ReadSparseModel's choice: binary when both exist.
  const std::string file =
      (fs::exists(model / "cameras.bin", ec) ? model / "cameras.bin" : model / "cameras.txt").string();
  const std::string who = step.empty()
                              ? "viewsphere's dense (CPU backend), mesh colours, measure and nerfstudio export support"
                              : "viewsphere's " + step + " supports";
  for (const auto& [id, camera] : session.model.cameras) {
    const CameraIntrinsics& k = camera.intrinsics;
    if (CameraModelNumParams(k.model) == 0)
      return Status(StatusCode::kUnsupported,
                    file + ": camera " + std::to_string(id) + " uses model " + k.model + "; " + who +
                        " SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL and OPENCV; undistort the images "
                        "with `colmap image_undistorter --image_path IMAGES --input_path " +
                        session.model_dir +
                        " --output_path OUT` (it writes PINHOLE cameras) and use OUT/sparse as the session's model "
                        "and OUT/images as its images");
    if (const Status valid = k.Check(); !valid.ok())
      return Status(StatusCode::kCorrupt, file + ": camera " + std::to_string(id) + ": " + valid.message() +
                                              "; re-run the reconstruction or fix the camera in the model");
  }
  return Status::Ok();
}

StatusOr<SessionModel> LoadSessionModel(const std::string& session_dir, int min_images) {
  SessionModelNeeds needs;
  needs.min_images = min_images;
  return LoadSessionModel(session_dir, needs);
}

StatusOr<SessionModel> LoadSessionModel(const std::string& session_dir, const SessionModelNeeds& needs) {
  const int min_images = needs.min_images;
  SessionModel out;
  out.session_dir = session_dir;
  out.model_dir = (fs::path(session_dir) / "model").string();
  std::error_code ec;
  if (!fs::is_directory(out.model_dir, ec))
    return Status(StatusCode::kNotFound, out.model_dir +
                                             ": no model; run `viewsphere replay`, `capture` or `demo` with this "
                                             "session first");
  StatusOr<SparseModel> model = ReadSparseModel(out.model_dir);
  if (!model.ok()) return model.status();
  out.model = std::move(model).value();
  if (static_cast<int>(out.model.images.size()) < min_images)
    return Status(StatusCode::kFailedPrecondition,
                  out.model_dir + ": the model has " + std::to_string(out.model.images.size()) +
                      " registered images, at least " + std::to_string(min_images) +
                      " are needed; capture more shots and resume the session");
  if (needs.supported_cameras) VS_RETURN_IF_ERROR(CheckSessionCameras(out, needs.step));
  // One manifest read for every name (VerifySession checksums every shot).
  const std::map<std::string, std::string> by_source = ShotsBySourceName(session_dir);
  const fs::path dir(session_dir);
  for (const auto& [id, image] : out.model.images) {
    StatusOr<std::string> path = FindImage(session_dir, image.name, by_source);
    if (!path.ok()) return path.status();
    out.image_paths[id] = *path;
    const fs::path mask = dir / "masks" / (image.name + ".png");
    if (fs::is_regular_file(mask, ec)) out.mask_paths[id] = mask.string();
  }
  const fs::path volume_path = fs::path(out.model_dir) / "object.json";
  if (fs::exists(volume_path, ec)) {
    StatusOr<ObjectVolume> volume = ReadObjectVolume(volume_path.string());
    if (!volume.ok()) return volume.status();
    out.volume = std::move(volume).value();
  }
  return out;
}

}  // namespace viewsphere
