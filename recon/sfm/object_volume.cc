#include "recon/sfm/object_volume.h"

#include "capture/durable_file.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

namespace viewsphere {
namespace {

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

bool ReadVec(const nlohmann::json& j, Eigen::Vector3d* v) {
  if (!j.is_array() || j.size() != 3) return false;
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_number()) return false;
    (*v)[i] = j[i].get<double>();
  }
  return true;
}

Status WriteJsonAtomically(const std::string& path, const nlohmann::json& j) {
  return WriteFileDurably(path, std::string_view(j.dump(2) + "\n"));
}

}  // namespace

bool ObjectVolume::Contains(const Eigen::Vector3d& x_model, double margin) const {
  const Eigen::Vector3d x = ToObject(x_model);
  const Eigen::Vector3d grow = margin * (box_max - box_min);
  return ((x - (box_min - grow)).array() >= 0.0).all() && ((box_max + grow - x).array() >= 0.0).all();
}

Status ObjectVolume::Check() const {
  if (!center.allFinite() || !model_from_object.allFinite())
    return Status(StatusCode::kInvalidArgument, "object volume: centre or axes are not finite");
  const Eigen::Matrix3d gram = model_from_object.transpose() * model_from_object;
  if (!gram.isIdentity(1e-6) || model_from_object.determinant() < 0.0)
    return Status(StatusCode::kInvalidArgument, "object volume: the axes are not orthonormal and right-handed");
  if (!(radius > 0.0) || !std::isfinite(radius)) return Status(StatusCode::kInvalidArgument, "object volume: radius must be > 0");
  if (!box_min.allFinite() || !box_max.allFinite() || !((box_max - box_min).array() > 0.0).all())
    return Status(StatusCode::kInvalidArgument, "object volume: box_min must be below box_max on every axis");
  return Status::Ok();
}

StatusOr<ObjectVolume> ReadObjectVolume(const std::string& path) {
  std::ifstream in(path);
  if (!in)
    return Status(StatusCode::kNotFound, path + ": no object volume (written by capture/replay/demo when the object frame is known)");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    return Status(StatusCode::kCorrupt, path + ": not valid JSON (" + e.what() + ")");
  }
  ObjectVolume volume;
  Eigen::Vector3d x, y, z;
  if (!j.is_object() || !ReadVec(j.value("center", nlohmann::json()), &volume.center) ||
      !ReadVec(j.value("x_axis", nlohmann::json()), &x) || !ReadVec(j.value("y_axis", nlohmann::json()), &y) ||
      !ReadVec(j.value("z_axis", nlohmann::json()), &z) || !ReadVec(j.value("box_min", nlohmann::json()), &volume.box_min) ||
      !ReadVec(j.value("box_max", nlohmann::json()), &volume.box_max) || !j.value("radius", nlohmann::json()).is_number())
    return Status(StatusCode::kCorrupt, path + ": needs center, x_axis, y_axis, z_axis, radius, box_min, box_max");
  volume.model_from_object.col(0) = x;
  volume.model_from_object.col(1) = y;
  volume.model_from_object.col(2) = z;
  volume.radius = j["radius"].get<double>();
  if (j.contains("support_z") && j["support_z"].is_number()) volume.support_z = j["support_z"].get<double>();
  volume.source = j.value("source", std::string("unknown"));
  if (Status s = volume.Check(); !s.ok()) return Status(StatusCode::kCorrupt, path + ": " + s.message());
  return volume;
}

Status WriteObjectVolume(const std::string& path, const ObjectVolume& volume) {
  VS_RETURN_IF_ERROR(volume.Check());
  nlohmann::json j = {{"center", Vec(volume.center)},
                      {"x_axis", Vec(volume.model_from_object.col(0))},
                      {"y_axis", Vec(volume.model_from_object.col(1))},
                      {"z_axis", Vec(volume.model_from_object.col(2))},
                      {"radius", volume.radius},
                      {"box_min", Vec(volume.box_min)},
                      {"box_max", Vec(volume.box_max)},
                      {"source", volume.source}};
  if (std::isfinite(volume.support_z)) j["support_z"] = volume.support_z;
  return WriteJsonAtomically(path, j);
}

Status WriteSupportPlane(const std::string& path, const Eigen::Vector4d& plane) {
  if (!plane.allFinite() || std::abs(plane.head<3>().norm() - 1.0) > 1e-6)
    return Status(StatusCode::kInvalidArgument, path + ": the support plane needs a unit normal");
  return WriteJsonAtomically(path, {{"plane", {plane[0], plane[1], plane[2], plane[3]}}});
}

StatusOr<Eigen::Vector4d> ReadSupportPlane(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status(StatusCode::kNotFound, path + ": no support plane (written by `viewsphere clean`)");
  try {
    nlohmann::json j;
    in >> j;
    const auto& p = j.at("plane");
    Eigen::Vector4d plane(p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>(), p.at(3).get<double>());
    if (!plane.allFinite() || std::abs(plane.head<3>().norm() - 1.0) > 1e-6)
      return Status(StatusCode::kCorrupt, path + ": the plane's normal is not a unit vector");
    return plane;
  } catch (const std::exception& e) {
    return Status(StatusCode::kCorrupt, path + ": needs {\"plane\": [nx, ny, nz, d]} (" + e.what() + ")");
  }
}

double SupportZFromPlane(const ObjectVolume& volume, const Eigen::Vector4d& plane) {
  return -(plane.head<3>().dot(volume.center) + plane[3]);
}

}  // namespace viewsphere
