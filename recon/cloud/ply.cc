#include "recon/cloud/ply.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <open3d/io/TriangleMeshIO.h>

namespace viewsphere {
namespace {
namespace fs = std::filesystem;

uint8_t ToByte(double c) { return static_cast<uint8_t>(std::lround(std::clamp(c, 0.0, 1.0) * 255.0)); }

void AppendFloat(std::vector<char>* out, double value) {
  const float f = static_cast<float>(value);
  char bytes[sizeof(float)];
  std::memcpy(bytes, &f, sizeof(float));
  out->insert(out->end(), bytes, bytes + sizeof(float));
}

// Serialises vertices (+ optional normals, colours) and faces; x86 and ARM
// Linux are little-endian, which the header promises.
std::vector<char> EncodePly(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& normals,
                            const std::vector<Eigen::Vector3d>& colors, const std::vector<Eigen::Vector3i>* faces) {
  const bool has_normals = !normals.empty() && normals.size() == points.size();
  const bool has_colors = !colors.empty() && colors.size() == points.size();
  std::string header = "ply\nformat binary_little_endian 1.0\ncomment viewsphere\n";
  header += "element vertex " + std::to_string(points.size()) + "\n";
  header += "property float x\nproperty float y\nproperty float z\n";
  if (has_normals) header += "property float nx\nproperty float ny\nproperty float nz\n";
  if (has_colors) header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (faces != nullptr) {
    header += "element face " + std::to_string(faces->size()) + "\n";
    header += "property list uchar int vertex_indices\n";
  }
  header += "end_header\n";
  std::vector<char> out(header.begin(), header.end());
  const size_t vertex_bytes = 12 + (has_normals ? 12 : 0) + (has_colors ? 3 : 0);
  out.reserve(out.size() + points.size() * vertex_bytes + (faces ? faces->size() * 13 : 0));
  for (size_t i = 0; i < points.size(); ++i) {
    for (int k = 0; k < 3; ++k) AppendFloat(&out, points[i][k]);
    if (has_normals) {
      for (int k = 0; k < 3; ++k) AppendFloat(&out, normals[i][k]);
    }
    if (has_colors) {
      for (int k = 0; k < 3; ++k) out.push_back(static_cast<char>(ToByte(colors[i][k])));
    }
  }
  if (faces != nullptr) {
    for (const Eigen::Vector3i& face : *faces) {
      out.push_back(3);
      for (int k = 0; k < 3; ++k) {
        const int32_t index = face[k];
        char bytes[4];
        std::memcpy(bytes, &index, 4);
        out.insert(out.end(), bytes, bytes + 4);
      }
    }
  }
  return out;
}

Status WriteAtomically(const std::string& path, const std::vector<char>& bytes) {
  const fs::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) fs::create_directories(target.parent_path(), ec);
  if (ec) return Status(StatusCode::kIoError, "cannot create folder " + target.parent_path().string() + ": " + ec.message());
  const std::string temp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) return Status(StatusCode::kIoError, "cannot write " + temp + "; check permissions and free space");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      fs::remove(temp, ec);
      return Status(StatusCode::kNoSpace, "writing " + temp + " failed (disk full?); " + path + " is unchanged");
    }
  }
  fs::rename(temp, path, ec);
  if (ec) {
    fs::remove(temp, ec);
    return Status(StatusCode::kIoError, "cannot move " + temp + " to " + path + ": " + ec.message());
  }
  return Status::Ok();
}

Status CheckReadable(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return Status(StatusCode::kNotFound, path + " does not exist");
  return Status::Ok();
}

}  // namespace

StatusOr<open3d::geometry::PointCloud> ReadCloudPly(const std::string& path) {
  VS_RETURN_IF_ERROR(CheckReadable(path));
  open3d::geometry::PointCloud cloud;
  open3d::io::ReadPointCloudOption option;
  option.format = "ply";
  if (!open3d::io::ReadPointCloud(path, cloud, option)) {
    // Open3D refuses a PLY with zero vertices; tell that apart from damage.
    std::ifstream in(path, std::ios::binary);
    std::string line;
    bool is_ply = false;
    while (std::getline(in, line) && line.rfind("end_header", 0) != 0) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line == "ply") is_ply = true;
      if (is_ply && line == "element vertex 0") return open3d::geometry::PointCloud();
    }
    return Status(StatusCode::kCorrupt, path + " is not a readable PLY point cloud; rerun the step that wrote it");
  }
  return cloud;
}

Status WriteCloudPly(const std::string& path, const open3d::geometry::PointCloud& cloud) {
  return WriteAtomically(path, EncodePly(cloud.points_, cloud.normals_, cloud.colors_, nullptr));
}

StatusOr<open3d::geometry::TriangleMesh> ReadMeshPly(const std::string& path) {
  VS_RETURN_IF_ERROR(CheckReadable(path));
  open3d::geometry::TriangleMesh mesh;
  open3d::io::ReadTriangleMeshOptions option;
  if (!open3d::io::ReadTriangleMesh(path, mesh, option)) {
    return Status(StatusCode::kCorrupt, path + " is not a readable PLY mesh; rerun `viewsphere mesh`");
  }
  return mesh;
}

Status WriteMeshPly(const std::string& path, const open3d::geometry::TriangleMesh& mesh) {
  return WriteAtomically(path, EncodePly(mesh.vertices_, mesh.vertex_normals_, mesh.vertex_colors_, &mesh.triangles_));
}

}  // namespace viewsphere
