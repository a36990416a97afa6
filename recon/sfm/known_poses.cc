#include "recon/sfm/known_poses.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>

#include <nlohmann/json.hpp>

#include "capture/durable_file.h"
#include "capture/folder_source.h"
#include "capture/session_store.h"
#include "recon/sfm/camera.h"
#include "recon/sfm/eval.h"

namespace viewsphere {

namespace fs = std::filesystem;

namespace {

constexpr char kPosesDir[] = "poses";
constexpr char kPosesInfo[] = "poses.json";

std::string SizeText(int64_t width, int64_t height) { return std::to_string(width) + "x" + std::to_string(height); }

// The file holding the model's cameras or images (binary wins, as ReadSparseModel picks).
std::string ModelFile(const std::string& dir, const std::string& stem) {
  std::error_code ec;
  const std::string binary = dir + "/" + stem + ".bin";
  return fs::exists(dir + "/cameras.bin", ec) ? binary : dir + "/" + stem + ".txt";
}

StatusOr<ImageHeader> ReadImageHeader(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kNotFound, "cannot open image " + path + "; check the folder");
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return ProbeImageHeader(bytes, path);
}

bool SameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.model == b.model && a.width == b.width && a.height == b.height && a.params == b.params;
}

}  // namespace

const KnownPose* KnownPoses::Find(const std::string& name) const {
  auto it = by_name.find(name);
  return it == by_name.end() ? nullptr : &it->second;
}

Status KnownPosesReadOptions::Check() const {
  if (!(max_quaternion_norm_error >= 0.0))
    return Status(StatusCode::kInvalidArgument, "max_quaternion_norm_error must be >= 0");
  return Status::Ok();
}

StatusOr<KnownPoses> ReadKnownPoses(const std::string& model_dir, const KnownPosesReadOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  std::error_code ec;
  if (!fs::is_directory(model_dir, ec))
    return Status(StatusCode::kNotFound, "--poses " + model_dir +
                                             " is not a folder; give the folder of a COLMAP model (cameras.txt and "
                                             "images.txt, or cameras.bin and images.bin)");
  const bool binary = fs::exists(model_dir + "/cameras.bin", ec);
  for (const char* stem : {"cameras", "images"}) {
    const std::string path = model_dir + "/" + stem + (binary ? ".bin" : ".txt");
    if (!fs::is_regular_file(path, ec))
      return Status(StatusCode::kNotFound, "the known poses have no " + path +
                                               "; a COLMAP model folder holds cameras.txt and images.txt (or "
                                               "cameras.bin and images.bin)");
  }
  ModelReadOptions read;
  read.points3D_optional = true;
  read.max_quaternion_norm_error = options.max_quaternion_norm_error;
  StatusOr<SparseModel> model = ReadSparseModel(model_dir, read);
  if (!model.ok()) return Status(model.status().code(), "known poses: " + model.status().message());
  const std::string cameras_file = ModelFile(model_dir, "cameras");
  const std::string images_file = ModelFile(model_dir, "images");
  for (const auto& [id, camera] : model->cameras) {
    if (!SfmCameraModelFromName(camera.intrinsics.model))
      return Status(StatusCode::kUnsupported,
                    cameras_file + ": camera " + std::to_string(id) + " has model " + camera.intrinsics.model +
                        ", which the SfM engine cannot project; give SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL "
                        "or OPENCV cameras (undistort the images with `colmap image_undistorter` first)");
    Status check = CheckSfmCamera(camera.intrinsics);
    if (!check.ok())
      return Status(check.code(), cameras_file + ": camera " + std::to_string(id) + ": " + check.message());
  }
  if (model->images.empty())
    return Status(StatusCode::kInvalidArgument,
                  images_file + " holds no image; the known poses need one image per replayed file");
  KnownPoses poses;
  poses.source_dir = model_dir;
  for (const auto& [id, image] : model->images) {
    auto camera = model->cameras.find(image.camera_id);
    if (camera == model->cameras.end())
      return Status(StatusCode::kCorrupt, images_file + ": image " + std::to_string(id) + " '" + image.name +
                                              "' refers to camera " + std::to_string(image.camera_id) +
                                              ", which " + cameras_file + " does not hold");
    KnownPose pose;
    pose.cam_from_world = image.cam_from_world;
    pose.intrinsics = camera->second.intrinsics;
    pose.intrinsics.source = "known-pose";
    if (!poses.by_name.emplace(image.name, pose).second)
      return Status(StatusCode::kInvalidArgument,
                    images_file + ": two images are named " + image.name + "; give each image its own name");
  }
  return poses;
}

StatusOr<KnownPosesMatch> MatchKnownPoses(const KnownPoses& poses, const std::vector<std::string>& image_paths) {
  KnownPosesMatch match;
  std::set<std::string> names;
  for (const std::string& path : image_paths) {
    const std::string name = fs::path(path).filename().string();
    names.insert(name);
    const KnownPose* pose = poses.Find(name);
    if (pose == nullptr)
      return Status(StatusCode::kNotFound, path + " has no pose in the known poses " + poses.source_dir +
                                               " (no image named " + name +
                                               "); add it to the model's images or remove the file from the folder");
    StatusOr<ImageHeader> header = ReadImageHeader(path);
    if (!header.ok()) return header.status();
    if (header->width != pose->intrinsics.width || header->height != pose->intrinsics.height)
      return Status(StatusCode::kInvalidArgument,
                    path + " is " + SizeText(header->width, header->height) + " but its camera in the known poses " +
                        poses.source_dir + " is " + SizeText(pose->intrinsics.width, pose->intrinsics.height) +
                        "; give the poses of the images as they are (or resize the images)");
    ++match.matched;
  }
  for (const auto& [name, pose] : poses.by_name)
    if (!names.count(name)) match.unused_names.push_back(name);
  return match;
}

SparseModel KnownPosesModel(const KnownPoses& poses) {
  SparseModel model;
  image_id_t next_image = 1;
  for (const auto& [name, pose] : poses.by_name) {
    camera_id_t camera_id = 0;
    for (const auto& [id, camera] : model.cameras)
      if (SameIntrinsics(camera.intrinsics, pose.intrinsics)) camera_id = id;
    if (camera_id == 0) {
      camera_id = static_cast<camera_id_t>(model.cameras.size() + 1);
      model.cameras[camera_id] = ModelCamera{camera_id, pose.intrinsics};
    }
    ModelImage image;
    image.image_id = next_image++;
    image.camera_id = camera_id;
    image.name = name;
    image.cam_from_world = pose.cam_from_world;
    model.images[image.image_id] = std::move(image);
  }
  return model;
}

std::optional<double> SessionPosesInfo::MetresPerUnit() const {
  if (unit == "m") return 1.0;
  if (unit == "mm") return 1e-3;
  return std::nullopt;
}

Status CheckPosesUnit(const std::string& unit) {
  if (unit.empty() || unit == "m" || unit == "mm") return Status::Ok();
  return Status(StatusCode::kInvalidArgument,
                "--poses-unit " + unit + " is not a unit; use m (1 model unit = 1 metre) or mm (1 unit = 1 millimetre)");
}

Status WriteSessionPoses(const std::string& session_dir, const KnownPoses& poses, const std::string& unit) {
  VS_RETURN_IF_ERROR(CheckPosesUnit(unit));
  const std::string dir = (fs::path(session_dir) / kPosesDir).string();
  VS_RETURN_IF_ERROR(WriteSparseModel(KnownPosesModel(poses), dir, ModelFormat::kText));
  nlohmann::json info = {{"unit", unit.empty() ? nlohmann::json(nullptr) : nlohmann::json(unit)},
                         {"source", EscapeNonUtf8(poses.source_dir)},
                         {"images", poses.by_name.size()}};
  return WriteFileDurably((fs::path(dir) / kPosesInfo).string(), info.dump(2) + "\n");
}

StatusOr<KnownPoses> ReadSessionPoses(const std::string& session_dir) {
  const std::string dir = (fs::path(session_dir) / kPosesDir).string();
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return Status(StatusCode::kNotFound, session_dir + " was replayed with known poses but " + dir +
                                             " (the session's copy of them) is gone; restore it or replay again");
  return ReadKnownPoses(dir);
}

StatusOr<std::optional<SessionPosesInfo>> ReadSessionPosesInfo(const std::string& session_dir) {
  const fs::path dir = fs::path(session_dir) / kPosesDir;
  const std::string path = (dir / kPosesInfo).string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return std::optional<SessionPosesInfo>();
  std::ifstream in(path);
  nlohmann::json json = nlohmann::json::parse(in, nullptr, false);
  if (json.is_discarded() || !json.is_object())
    return Status(StatusCode::kCorrupt, path + " is not a JSON object; replay the session with --poses again");
  SessionPosesInfo info;
  info.dir = dir.string();
  try {
    if (json.contains("unit") && !json["unit"].is_null()) info.unit = json["unit"].get<std::string>();
    info.source_dir = json.value("source", std::string());
    info.num_images = json.value("images", 0);
  } catch (const nlohmann::json::exception& e) {
    return Status(StatusCode::kCorrupt, path + ": " + e.what() + "; replay the session with --poses again");
  }
  if (Status unit = CheckPosesUnit(info.unit); !unit.ok())
    return Status(StatusCode::kCorrupt, path + ": unit \"" + info.unit + "\" is not m or mm");
  return std::optional<SessionPosesInfo>(info);
}

StatusOr<KnownPoses> KnownPosesFromMiddlebury(const std::string& par_path) {
  StatusOr<std::map<std::string, MiddleburyCamera>> cameras = ReadMiddleburyCameras(par_path);
  if (!cameras.ok()) return cameras.status();
  KnownPoses poses;
  poses.source_dir = par_path;
  const fs::path folder = fs::path(par_path).parent_path();
  for (const auto& [name, camera] : *cameras) {
    const Eigen::Matrix3d& K = camera.K;
    if (K(0, 1) != 0.0 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0)
      return Status(StatusCode::kUnsupported, par_path + ": " + name +
                                                  " has a K with skew or a last row other than (0 0 1); PINHOLE "
                                                  "cannot hold it");
    StatusOr<ImageHeader> header = ReadImageHeader((folder / name).string());
    if (!header.ok())
      return Status(header.status().code(), header.status().message() + " (the size of " + name + " in " + par_path +
                                                " is read from it)");
    KnownPose pose;
    pose.cam_from_world = camera.cam_from_world;
    pose.intrinsics.model = "PINHOLE";
    pose.intrinsics.width = static_cast<int>(header->width);
    pose.intrinsics.height = static_cast<int>(header->height);
    pose.intrinsics.params = {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
    pose.intrinsics.source = "known-pose";
    VS_RETURN_IF_ERROR(CheckSfmCamera(pose.intrinsics));
    poses.by_name[name] = pose;
  }
  return poses;
}

}  // namespace viewsphere
