#include "recon/sfm/eval.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "capture/stats.h"

namespace viewsphere {

namespace {

Rigid3d FromRotationMatrix(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  // Re-orthonormalize: reference files carry rounded matrices.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d Rn = svd.matrixU() * svd.matrixV().transpose();
  if (Rn.determinant() < 0) Rn = -Rn;
  return Rigid3d(Eigen::Quaterniond(Rn), t);
}

}  // namespace

std::map<std::string, Rigid3d> ModelPoses(const SparseModel& model) {
  std::map<std::string, Rigid3d> poses;
  for (const auto& [id, image] : model.images) poses[image.name] = image.cam_from_world;
  return poses;
}

StatusOr<PoseErrors> ComparePoses(const std::map<std::string, Rigid3d>& estimated,
                                  const std::map<std::string, Rigid3d>& reference) {
  std::vector<std::string> names;
  for (const auto& [name, pose] : estimated)
    if (reference.count(name)) names.push_back(name);
  if (names.size() < 3)
    return Status(StatusCode::kInvalidArgument, "only " + std::to_string(names.size()) +
                                                    " images have both an estimated and a reference pose; need 3");
  Eigen::Matrix3Xd src(3, names.size()), dst(3, names.size());
  for (size_t i = 0; i < names.size(); ++i) {
    src.col(i) = CameraCenter(estimated.at(names[i]));
    dst.col(i) = CameraCenter(reference.at(names[i]));
  }
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
  PoseErrors errors;
  errors.num_compared = static_cast<int>(names.size());
  const Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
  errors.alignment.scale = std::cbrt(sR.determinant());
  errors.alignment.rotation = sR / errors.alignment.scale;
  errors.alignment.translation = T.topRightCorner<3, 1>();
  std::vector<double> rotations, positions;
  for (size_t i = 0; i < names.size(); ++i) {
    // cam_from_reference = cam_from_estimate * estimate_from_reference.
    const Eigen::Matrix3d R_est =
        estimated.at(names[i]).rotation.toRotationMatrix() * errors.alignment.rotation.transpose();
    const Eigen::Matrix3d R_ref = reference.at(names[i]).rotation.toRotationMatrix();
    const Eigen::AngleAxisd difference(R_ref.transpose() * R_est);
    const double rotation_deg = std::abs(difference.angle()) * 180.0 / M_PI;
    const double position = (errors.alignment.Apply(src.col(i)) - dst.col(i)).norm();
    errors.rotation_deg[names[i]] = rotation_deg;
    errors.position[names[i]] = position;
    rotations.push_back(rotation_deg);
    positions.push_back(position);
  }
  errors.median_rotation_deg = Median(rotations);
  errors.max_rotation_deg = *std::max_element(rotations.begin(), rotations.end());
  errors.median_position = Median(std::move(positions));
  return errors;
}

StatusOr<std::map<std::string, MiddleburyCamera>> ReadMiddleburyCameras(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status(StatusCode::kNotFound, "cannot open Middlebury camera file " + path);
  int count = 0;
  if (!(in >> count) || count <= 0)
    return Status(StatusCode::kCorrupt, path + ": first line must be the number of images");
  std::map<std::string, MiddleburyCamera> cameras;
  for (int i = 0; i < count; ++i) {
    std::string name;
    double v[21];
    in >> name;
    for (double& x : v) in >> x;
    if (!in)
      return Status(StatusCode::kCorrupt,
                    path + ": line " + std::to_string(i + 2) + " must be 'name k11..k33 r11..r33 t1 t2 t3'");
    MiddleburyCamera camera;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) camera.K(r, c) = v[r * 3 + c];
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = v[9 + r * 3 + c];
    camera.cam_from_world = FromRotationMatrix(R, Eigen::Vector3d(v[18], v[19], v[20]));
    cameras[name] = camera;
  }
  return cameras;
}

StatusOr<std::map<std::string, Rigid3d>> ReadSplatCameras(const std::string& path, const std::string& extension) {
  std::ifstream in(path);
  if (!in) return Status(StatusCode::kNotFound, "cannot open camera file " + path);
  nlohmann::json json;
  try {
    in >> json;
  } catch (const std::exception& e) {
    return Status(StatusCode::kCorrupt, path + " is not JSON: " + e.what());
  }
  if (!json.is_array()) return Status(StatusCode::kCorrupt, path + ": expected an array of cameras");
  std::map<std::string, Rigid3d> poses;
  try {
    for (const nlohmann::json& camera : json) {
      const std::string name = camera.at("img_name").get<std::string>() + extension;
      Eigen::Matrix3d world_from_cam;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) world_from_cam(r, c) = camera.at("rotation").at(r).at(c).get<double>();
      Eigen::Vector3d center;
      for (int k = 0; k < 3; ++k) center[k] = camera.at("position").at(k).get<double>();
      const Eigen::Matrix3d R = world_from_cam.transpose();
      poses[name] = FromRotationMatrix(R, -(R * center));
    }
  } catch (const std::exception& e) {
    return Status(StatusCode::kCorrupt, path + ": camera entry without img_name/rotation/position: " + e.what());
  }
  return poses;
}

}  // namespace viewsphere
