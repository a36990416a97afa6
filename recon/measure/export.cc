#include "recon/measure/export.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include <nlohmann/json.hpp>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>

#include "capture/durable_file.h"
#include "recon/cloud/ply.h"
#include "recon/measure/measure.h"
#include "recon/sfm/session_model.h"

namespace viewsphere {
namespace fs = std::filesystem;
namespace {

nlohmann::json Matrix(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

Status WriteJsonAtomic(const fs::path& path, const nlohmann::json& j) {
  return WriteFileDurably(path.string(), std::string_view(j.dump(2) + "\n"));
}

// The best cloud: dense/cleaned.ply, dense/fused.ply, else the sparse points.
StatusOr<open3d::geometry::PointCloud> BestCloud(const SessionModel& session, std::string* source) {
  open3d::geometry::PointCloud cloud;
  std::error_code ec;
  for (const char* rel : {"dense/cleaned.ply", "dense/fused.ply"}) {
    const fs::path path = fs::path(session.session_dir) / rel;
    if (!fs::is_regular_file(path, ec)) continue;
    StatusOr<open3d::geometry::PointCloud> read = ReadCloudPly(path.string());
    if (!read.ok()) return read.status();
    if (read->points_.empty())
      return Status(StatusCode::kCorrupt, path.string() + ": empty point cloud; run the step that wrote it again");
    *source = rel;
    return read;
  }
  for (const auto& [id, point] : session.model.points3D) {
    cloud.points_.push_back(point.xyz);
    cloud.colors_.emplace_back(point.rgb[0] / 255.0, point.rgb[1] / 255.0, point.rgb[2] / 255.0);
  }
  *source = "model/points3D (sparse)";
  return cloud;
}

StatusOr<open3d::geometry::TriangleMesh> SessionMesh(const std::string& session_dir, bool required) {
  const fs::path path = fs::path(session_dir) / "mesh" / "mesh.ply";
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    if (!required) return open3d::geometry::TriangleMesh();
    return Status(StatusCode::kNotFound, path.string() + ": no mesh; run `viewsphere mesh " + session_dir + "` first");
  }
  StatusOr<open3d::geometry::TriangleMesh> mesh = ReadMeshPly(path.string());
  if (!mesh.ok()) return mesh.status();
  if (mesh->triangles_.empty())
    return Status(StatusCode::kCorrupt, path.string() + ": has no triangles; run `viewsphere mesh` again");
  return mesh;
}

void TransformCloud(const ExportTransform& t, open3d::geometry::PointCloud* cloud) {
  for (Eigen::Vector3d& p : cloud->points_) p = t.Apply(p);
  for (Eigen::Vector3d& n : cloud->normals_) n = t.rotation * n;
}

void TransformMesh(const ExportTransform& t, open3d::geometry::TriangleMesh* mesh) {
  for (Eigen::Vector3d& p : mesh->vertices_) p = t.Apply(p);
  for (Eigen::Vector3d& n : mesh->vertex_normals_) n = t.rotation * n;
  for (Eigen::Vector3d& n : mesh->triangle_normals_) n = t.rotation * n;
}

// Open3D picks the format by the extension, which the temp name keeps.
Status WriteCloud(const fs::path& path, const open3d::geometry::PointCloud& cloud) {
  return WriteFileDurably(path.string(), [&cloud, &path](const std::string& temp) {
    open3d::io::WritePointCloudOption option;
    option.write_ascii = open3d::io::WritePointCloudOption::IsAscii::Binary;
    if (!open3d::io::WritePointCloud(temp, cloud, option))
      return Status(StatusCode::kIoError, path.string() + ": cannot write the point cloud");
    return Status::Ok();
  });
}

Status WriteMesh(const fs::path& path, const open3d::geometry::TriangleMesh& mesh) {
  return WriteFileDurably(path.string(), [&mesh, &path](const std::string& temp) {
    if (!open3d::io::WriteTriangleMesh(temp, mesh, /*write_ascii=*/false, /*compressed=*/false,
                                       /*write_vertex_normals=*/mesh.HasVertexNormals(),
                                       /*write_vertex_colors=*/mesh.HasVertexColors(), /*write_triangle_uvs=*/false))
      return Status(StatusCode::kIoError, path.string() + ": cannot write the mesh");
    return Status::Ok();
  });
}

Status WriteBytesAtomic(const fs::path& path, const std::string& bytes) {
  return WriteFileDurably(path.string(), std::string_view(bytes));
}

template <typename T>
void AppendLe(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // x86 and ARM Linux are little-endian, as glTF is
  out->append(bytes, sizeof(T));
}

std::string Base64(const std::string& bytes) {
  static const char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    for (int shift : {18, 12, 6, 0}) out += kAlphabet[(v >> shift) & 63];
  }
  if (i < bytes.size()) {
    const bool two = i + 1 < bytes.size();
    const uint32_t v = (uint8_t(bytes[i]) << 16) | (two ? uint8_t(bytes[i + 1]) << 8 : 0);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += two ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// A mesh as glTF 2.0: the JSON document and its one binary buffer (uint32
// indices, float32 positions, unit normals and colours in [0, 1]). The
// accessors' min/max are those of the data they describe, as the Khronos
// validator checks (Open3D 0.16's writer declared the index max of another
// array, and put a data: URI into the GLB's buffer 0).
struct GltfAsset {
  nlohmann::json json;
  std::string bin;
};

StatusOr<GltfAsset> EncodeGltf(const open3d::geometry::TriangleMesh& mesh, const std::string& what) {
  const size_t n = mesh.vertices_.size();
  if (n == 0 || mesh.triangles_.empty())
    return Status(StatusCode::kFailedPrecondition, what + ": the mesh has no triangles to export");
  if (n > std::numeric_limits<uint32_t>::max())
    return Status(StatusCode::kFailedPrecondition, what + ": more vertices than glTF's 32-bit indices address");
  GltfAsset asset;
  nlohmann::json views = nlohmann::json::array(), accessors = nlohmann::json::array();
  // One buffer view and one accessor per array; every element is 4 bytes, so every offset stays aligned.
  auto add = [&](int target, int component_type, size_t count, const char* type, nlohmann::json min,
                 nlohmann::json max, size_t begin) {
    views.push_back(
        {{"buffer", 0}, {"byteOffset", begin}, {"byteLength", asset.bin.size() - begin}, {"target", target}});
    nlohmann::json accessor = {{"bufferView", views.size() - 1}, {"componentType", component_type}, {"count", count},
                               {"type", type}};
    if (!min.is_null()) accessor["min"] = min;
    if (!max.is_null()) accessor["max"] = max;
    accessors.push_back(accessor);
    return static_cast<int>(accessors.size() - 1);
  };
  constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963, kUnsignedInt = 5125, kFloat = 5126;

  size_t begin = asset.bin.size();
  uint32_t min_index = std::numeric_limits<uint32_t>::max(), max_index = 0;
  for (const Eigen::Vector3i& t : mesh.triangles_)
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || static_cast<size_t>(t[k]) >= n)
        return Status(StatusCode::kCorrupt, what + ": a triangle refers to vertex " + std::to_string(t[k]) + " of " +
                                                std::to_string(n) + "; run `viewsphere mesh` again");
      const uint32_t index = static_cast<uint32_t>(t[k]);
      min_index = std::min(min_index, index);
      max_index = std::max(max_index, index);
      AppendLe(&asset.bin, index);
    }
  const int indices = add(kElementArrayBuffer, kUnsignedInt, 3 * mesh.triangles_.size(), "SCALAR", {min_index},
                          {max_index}, begin);

  // Min/max of the float32 values actually stored.
  auto vec3 = [&](const std::vector<Eigen::Vector3d>& values, bool with_bounds, const auto& convert) {
    const size_t start = asset.bin.size();
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity()), hi = -lo;
    for (const Eigen::Vector3d& v : values) {
      const Eigen::Vector3f f = convert(v);
      lo = lo.cwiseMin(f);
      hi = hi.cwiseMax(f);
      for (int k = 0; k < 3; ++k) AppendLe(&asset.bin, f[k]);
    }
    nlohmann::json min, max;
    if (with_bounds) {
      min = {lo.x(), lo.y(), lo.z()};
      max = {hi.x(), hi.y(), hi.z()};
    }
    return add(kArrayBuffer, kFloat, values.size(), "VEC3", min, max, start);
  };
  for (const Eigen::Vector3d& p : mesh.vertices_)
    if (!p.allFinite())
      return Status(StatusCode::kCorrupt, what + ": a vertex is not finite; run `viewsphere mesh` again");
  nlohmann::json attributes;
  attributes["POSITION"] =
      vec3(mesh.vertices_, true, [](const Eigen::Vector3d& v) { return Eigen::Vector3f(v.cast<float>()); });
  if (mesh.HasVertexNormals())
    attributes["NORMAL"] = vec3(mesh.vertex_normals_, false, [](const Eigen::Vector3d& v) {
      // glTF normals are unit vectors; a degenerate one becomes +z.
      const Eigen::Vector3f f = v.cast<float>();
      const float length = f.norm();
      return std::isfinite(length) && length > 1e-12f ? Eigen::Vector3f(f / length) : Eigen::Vector3f::UnitZ();
    });
  if (mesh.HasVertexColors())
    attributes["COLOR_0"] = vec3(mesh.vertex_colors_, false, [](const Eigen::Vector3d& v) {
      Eigen::Vector3f f = v.cast<float>();
      for (int k = 0; k < 3; ++k) f[k] = std::isfinite(f[k]) ? std::clamp(f[k], 0.0f, 1.0f) : 0.0f;
      return f;
    });

  asset.json = {
      {"asset", {{"version", "2.0"}, {"generator", "viewsphere export"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", "mesh"}}}},
      {"meshes", {{{"name", "mesh"}, {"primitives", {{{"attributes", attributes}, {"indices", indices},
                                                      {"material", 0}, {"mode", 4}}}}}}},
      // Vertex colours carry the look: not metallic, fully rough, both sides visible.
      {"materials", {{{"name", "vertex colours"},
                      {"pbrMetallicRoughness", {{"metallicFactor", 0.0}, {"roughnessFactor", 1.0}}},
                      {"doubleSided", true}}}},
      {"bufferViews", views},
      {"accessors", accessors},
      {"buffers", {{{"byteLength", asset.bin.size()}}}},
  };
  return asset;
}

// mesh.gltf: the buffer embedded as a data: URI (one self-contained file).
Status WriteGltf(const fs::path& path, const open3d::geometry::TriangleMesh& mesh) {
  StatusOr<GltfAsset> asset = EncodeGltf(mesh, path.string());
  if (!asset.ok()) return asset.status();
  asset->json["buffers"][0]["uri"] = "data:application/octet-stream;base64," + Base64(asset->bin);
  return WriteBytesAtomic(path, asset->json.dump() + "\n");
}

// mesh.glb: header, JSON chunk (space-padded), BIN chunk (zero-padded); buffer 0 is the BIN chunk (no uri).
Status WriteGlb(const fs::path& path, const open3d::geometry::TriangleMesh& mesh) {
  StatusOr<GltfAsset> asset = EncodeGltf(mesh, path.string());
  if (!asset.ok()) return asset.status();
  std::string json = asset->json.dump();
  json.append((4 - json.size() % 4) % 4, ' ');
  std::string& bin = asset->bin;
  bin.append((4 - bin.size() % 4) % 4, '\0');
  const uint64_t total = 12 + 8 + json.size() + 8 + bin.size();
  if (total > std::numeric_limits<uint32_t>::max())
    return Status(StatusCode::kFailedPrecondition, path.string() + ": the mesh is too large for a GLB (4 GiB); use "
                                                                   "--format ply or obj");
  std::string out;
  out.reserve(total);
  AppendLe<uint32_t>(&out, 0x46546C67);  // "glTF"
  AppendLe<uint32_t>(&out, 2);
  AppendLe<uint32_t>(&out, static_cast<uint32_t>(total));
  AppendLe<uint32_t>(&out, static_cast<uint32_t>(json.size()));
  AppendLe<uint32_t>(&out, 0x4E4F534A);  // "JSON"
  out += json;
  AppendLe<uint32_t>(&out, static_cast<uint32_t>(bin.size()));
  AppendLe<uint32_t>(&out, 0x004E4942);  // "BIN\0"
  out += bin;
  return WriteBytesAtomic(path, out);
}

// nerfstudio's camera fields for one COLMAP camera (OPENCV with k1, k2, p1, p2).
nlohmann::json NerfstudioIntrinsics(const CameraIntrinsics& intrinsics) {
  std::vector<double> k = intrinsics.DistortionCoeffs();
  k.resize(4, 0.0);
  return {{"camera_model", "OPENCV"}, {"fl_x", intrinsics.fx()}, {"fl_y", intrinsics.fy()},
          {"cx", intrinsics.cx()},    {"cy", intrinsics.cy()},   {"w", intrinsics.width},
          {"h", intrinsics.height},   {"k1", k[0]},              {"k2", k[1]},
          {"p1", k[2]},               {"p2", k[3]}};
}

}  // namespace

const char* ExportFormatName(ExportFormat format) {
  switch (format) {
    case ExportFormat::kColmap: return "colmap";
    case ExportFormat::kPly: return "ply";
    case ExportFormat::kObj: return "obj";
    case ExportFormat::kGltf: return "gltf";
    case ExportFormat::kNerfstudio: return "nerfstudio";
  }
  return "?";
}

StatusOr<ExportFormat> ParseExportFormat(const std::string& name) {
  for (ExportFormat f : {ExportFormat::kColmap, ExportFormat::kPly, ExportFormat::kObj, ExportFormat::kGltf,
                         ExportFormat::kNerfstudio})
    if (name == ExportFormatName(f)) return f;
  return Status(StatusCode::kInvalidArgument,
                "unknown export format '" + name + "'; use colmap, ply, obj, gltf or nerfstudio");
}

Rigid3d ExportTransform::CamFromExport(const Rigid3d& cam_from_model) const {
  // x_cam = R_c x + t_c with x = R^T (x' - t) / s; scaling the camera frame by s keeps it rigid.
  const Eigen::Matrix3d R = cam_from_model.rotation.toRotationMatrix() * rotation.transpose();
  const Eigen::Vector3d t = scale * cam_from_model.translation - R * translation;
  return Rigid3d(Eigen::Quaterniond(R), t);
}

SparseModel TransformModel(const SparseModel& model, const ExportTransform& transform) {
  SparseModel out = model;
  for (auto& [id, image] : out.images) image.cam_from_world = transform.CamFromExport(image.cam_from_world);
  for (auto& [id, point] : out.points3D) {
    point.xyz = transform.Apply(point.xyz);
    // The reprojection error is in pixels and does not change.
  }
  return out;
}

Status ExportOptions::Check() const { return verify_with_colmap ? colmap.Check() : Status::Ok(); }

StatusOr<ExportResult> ExportSession(const std::string& session_dir, const ExportOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  auto progress = [&](const std::string& line) {
    if (options.on_progress) options.on_progress(line);
  };
  // Only the nerfstudio export reads the cameras (fx, fy, cx, cy, k1..p2);
  // the COLMAP export passes any model on and the mesh formats use none.
  SessionModelNeeds needs;
  needs.min_images = 1;
  needs.supported_cameras = options.format == ExportFormat::kNerfstudio;
  needs.step = "nerfstudio export";
  StatusOr<SessionModel> session = LoadSessionModel(session_dir, needs);
  if (!session.ok()) return session.status();
  if (session->model.images.empty() || session->model.cameras.empty())
    return Status(StatusCode::kFailedPrecondition,
                  session->model_dir + ": the model has no registered images; nothing to export");

  ExportResult result;
  result.out_dir = options.out_dir.empty()
                       ? (fs::path(session_dir) / "export" / ExportFormatName(options.format)).string()
                       : options.out_dir;
  if (options.metric) {
    StatusOr<std::optional<ScaleEstimate>> scale = ReadMeasuredScale(session_dir);
    if (!scale.ok()) return scale.status();
    if (*scale) {
      result.transform.scale = (*scale)->m_per_unit;
      result.metric = true;
      result.scale_source = (*scale)->source;
      // A model rebuilt after the measurement has another gauge: say so.
      std::error_code time_ec;
      const auto measured = fs::last_write_time(fs::path(session_dir) / "measure.json", time_ec);
      for (const char* file : {"images.bin", "images.txt"}) {
        const auto modelled = fs::last_write_time(fs::path(session->model_dir) / file, time_ec);
        if (!time_ec && modelled > measured)
          result.notes.push_back("measure.json is older than the model: its scale may not fit the model any more; "
                                 "run `viewsphere measure` again");
      }
    } else {
      result.notes.push_back("no scale in " + session_dir +
                             "/measure.json: exported in model units; run `viewsphere measure` with a scale source "
                             "for metres");
    }
  }
  if (options.object_frame) {
    if (session->volume) {
      // x' = s R^T (x - c)
      result.transform.rotation = session->volume->model_from_object.transpose();
      result.transform.translation = -result.transform.scale * (result.transform.rotation * session->volume->center);
    } else {
      result.notes.push_back("no object.json: the model frame is kept");
    }
  }
  const ExportTransform& transform = result.transform;
  const fs::path out(result.out_dir);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) return Status(StatusCode::kIoError, result.out_dir + ": cannot create the folder: " + ec.message());
  auto wrote = [&](const std::string& rel) {
    result.files.push_back(rel);
    progress("wrote " + (out / rel).string());
  };

  switch (options.format) {
    case ExportFormat::kColmap: {
      const SparseModel model = TransformModel(session->model, transform);
      VS_RETURN_IF_ERROR(WriteSparseModel(model, (out / "bin").string(), ModelFormat::kBinary));
      for (const char* f : {"bin/cameras.bin", "bin/images.bin", "bin/points3D.bin"}) wrote(f);
      VS_RETURN_IF_ERROR(WriteSparseModel(model, (out / "txt").string(), ModelFormat::kText));
      for (const char* f : {"txt/cameras.txt", "txt/images.txt", "txt/points3D.txt"}) wrote(f);
      if (options.verify_with_colmap) {
        ColmapRunner runner(options.colmap);
        StatusOr<ColmapRunResult> run = runner.Run({"model_analyzer", "--path", (out / "bin").string()});
        if (!run.ok())
          return Status(run.status().code(), "exported to " + result.out_dir + ", but the check failed: " +
                                                 run.status().message());
        progress("colmap model_analyzer read " + (out / "bin").string());
      }
      break;
    }
    case ExportFormat::kPly: {
      std::string source;
      StatusOr<open3d::geometry::PointCloud> cloud = BestCloud(*session, &source);
      if (!cloud.ok()) return cloud.status();
      if (cloud->points_.empty())
        return Status(StatusCode::kFailedPrecondition,
                      session_dir + ": no points to export (no dense cloud and an empty sparse model)");
      TransformCloud(transform, &*cloud);
      VS_RETURN_IF_ERROR(WriteCloud(out / "cloud.ply", *cloud));
      wrote("cloud.ply");
      result.notes.push_back("cloud.ply from " + source + " (" + std::to_string(cloud->points_.size()) + " points)");
      StatusOr<open3d::geometry::TriangleMesh> mesh = SessionMesh(session_dir, false);
      if (!mesh.ok()) return mesh.status();
      if (!mesh->triangles_.empty()) {
        TransformMesh(transform, &*mesh);
        VS_RETURN_IF_ERROR(WriteMesh(out / "mesh.ply", *mesh));
        wrote("mesh.ply");
      } else {
        result.notes.push_back("no mesh/mesh.ply: only the cloud was exported");
      }
      break;
    }
    case ExportFormat::kObj:
    case ExportFormat::kGltf: {
      StatusOr<open3d::geometry::TriangleMesh> mesh = SessionMesh(session_dir, true);
      if (!mesh.ok()) return mesh.status();
      TransformMesh(transform, &*mesh);
      if (options.format == ExportFormat::kObj) {
        VS_RETURN_IF_ERROR(WriteMesh(out / "mesh.obj", *mesh));
        wrote("mesh.obj");
        if (fs::is_regular_file(out / "mesh.mtl", ec)) result.files.push_back("mesh.mtl");
      } else {
        VS_RETURN_IF_ERROR(WriteGltf(out / "mesh.gltf", *mesh));
        wrote("mesh.gltf");
        VS_RETURN_IF_ERROR(WriteGlb(out / "mesh.glb", *mesh));
        wrote("mesh.glb");
      }
      break;
    }
    case ExportFormat::kNerfstudio: {
      const fs::path images_dir = out / "images";
      fs::create_directories(images_dir, ec);
      if (ec) return Status(StatusCode::kIoError, images_dir.string() + ": cannot create: " + ec.message());
      nlohmann::json j;
      const bool single_camera = session->model.cameras.size() == 1;
      if (single_camera) j = NerfstudioIntrinsics(session->model.cameras.begin()->second.intrinsics);
      j["frames"] = nlohmann::json::array();
      Eigen::Matrix4d gl_from_cv = Eigen::Matrix4d::Identity();
      gl_from_cv(1, 1) = -1.0;
      gl_from_cv(2, 2) = -1.0;
      size_t done = 0;
      for (const auto& [id, image] : session->model.images) {
        const fs::path source = fs::absolute(session->image_paths.at(id));
        const fs::path target = images_dir / image.name;
        fs::create_directories(target.parent_path(), ec);
        if (options.link_images) {
          fs::remove(target, ec);
          ec.clear();
          fs::create_symlink(source, target, ec);
          if (ec)
            return Status(StatusCode::kIoError,
                          target.string() + ": cannot link " + source.string() + ": " + ec.message());
        } else {
          VS_RETURN_IF_ERROR(WriteFileDurably(target.string(), [&source, &target](const std::string& temp) {
            std::error_code copy_ec;
            fs::copy_file(source, temp, fs::copy_options::overwrite_existing, copy_ec);
            if (copy_ec)
              return Status(StatusCode::kIoError,
                            target.string() + ": cannot copy " + source.string() + ": " + copy_ec.message());
            return Status::Ok();
          }));
        }
        const Rigid3d cam_from_export = transform.CamFromExport(image.cam_from_world);
        Eigen::Matrix4d export_from_cam = Eigen::Matrix4d::Identity();
        const Rigid3d inv = cam_from_export.Inverse();
        export_from_cam.topLeftCorner<3, 3>() = inv.rotation.toRotationMatrix();
        export_from_cam.topRightCorner<3, 1>() = inv.translation;
        // OpenCV camera axes (y down, z forward) -> OpenGL (y up, z back).
        const Eigen::Matrix4d c2w = export_from_cam * gl_from_cv;
        nlohmann::json frame = {{"file_path", "images/" + image.name}, {"transform_matrix", Matrix(c2w)},
                                {"colmap_im_id", id}};
        if (!single_camera) frame.update(NerfstudioIntrinsics(session->model.cameras.at(image.camera_id).intrinsics));
        j["frames"].push_back(frame);
        if (++done % 10 == 0 || done == session->model.images.size())
          progress("images: " + std::to_string(done) + "/" + std::to_string(session->model.images.size()));
      }
      open3d::geometry::PointCloud sparse;
      for (const auto& [pid, point] : session->model.points3D) {
        sparse.points_.push_back(transform.Apply(point.xyz));
        sparse.colors_.emplace_back(point.rgb[0] / 255.0, point.rgb[1] / 255.0, point.rgb[2] / 255.0);
      }
      if (!sparse.points_.empty()) {
        VS_RETURN_IF_ERROR(WriteCloud(out / "sparse_pc.ply", sparse));
        wrote("sparse_pc.ply");
        j["ply_file_path"] = "sparse_pc.ply";
      }
      VS_RETURN_IF_ERROR(WriteJsonAtomic(out / "transforms.json", j));
      wrote("transforms.json");
      break;
    }
  }

  nlohmann::json info = {{"format", ExportFormatName(options.format)},
                         {"session", session_dir},
                         {"metric", result.metric},
                         {"units", result.metric ? "metres" : "model units"},
                         {"scale_source", result.scale_source},
                         {"export_from_model", {{"scale", transform.scale},
                                                {"rotation", Matrix(transform.rotation)},
                                                {"translation", {transform.translation.x(), transform.translation.y(),
                                                                 transform.translation.z()}}}},
                         {"files", result.files},
                         {"notes", result.notes}};
  VS_RETURN_IF_ERROR(WriteJsonAtomic(out / "export.json", info));
  return result;
}

}  // namespace viewsphere
