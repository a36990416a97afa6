#include "recon/cloud/ply.h"

#include "capture/durable_file.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>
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
  return WriteFileDurably(path, std::string_view(bytes.data(), bytes.size()));
}

Status CheckReadable(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return Status(StatusCode::kNotFound, path + " does not exist");
  return Status::Ok();
}

// Bytes of a PLY scalar type, 0 for an unknown name.
uint64_t PlyTypeBytes(const std::string& type) {
  static const std::pair<const char*, uint64_t> kTypes[] = {
      {"char", 1},  {"uchar", 1},  {"int8", 1},  {"uint8", 1},  {"short", 2},   {"ushort", 2},   {"int16", 2},
      {"uint16", 2}, {"int", 4},   {"uint", 4},  {"int32", 4},  {"uint32", 4},  {"float", 4},    {"float32", 4},
      {"double", 8}, {"float64", 8}};
  for (const auto& [name, bytes] : kTypes)
    if (type == name) return bytes;
  return 0;
}

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  uint64_t min_row_bytes = 0;  // binary: fixed properties + one count per list
  uint64_t values = 0;         // ascii: at least one value per property (a list's count)
};

Status BadHeader(const std::string& path, const std::string& what) {
  return Status(StatusCode::kCorrupt, path + ": " + what + "; the file is damaged or not a PLY: rerun the step that "
                                                           "wrote it");
}

}  // namespace

Status CheckPlyHeader(const std::string& path) {
  VS_RETURN_IF_ERROR(CheckReadable(path));
  std::error_code ec;
  const uint64_t file_size = fs::file_size(path, ec);
  if (ec) return Status(StatusCode::kIoError, path + ": cannot read its size: " + ec.message());
  std::ifstream file(path, std::ios::binary);
  if (!file) return Status(StatusCode::kIoError, path + ": cannot open");
  // The header is text up to "end_header"; no writer needs more than 1 MiB of it.
  constexpr uint64_t kMaxHeaderBytes = 1 << 20;
  std::string head(std::min(file_size, kMaxHeaderBytes), '\0');
  file.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(file.gcount()));
  std::istringstream in(head);
  std::string line;
  std::string format;
  std::vector<PlyElement> elements;
  bool first = true, ended = false;
  int line_number = 0;
  uint64_t header_bytes = 0;
  while (!ended && std::getline(in, line)) {
    ++line_number;
    // A line cut by the 1 MiB window (no newline) is not a whole header line.
    if (in.eof() && head.size() == kMaxHeaderBytes) break;
    header_bytes += line.size() + (in.eof() ? 0 : 1);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    // Open3D's PLY parser (RPly) splits lines at other control characters
    // (a carriage return inside a line): it would then read elements this
    // check never saw (ply_fuzz: a face element hidden behind a "\r", whose
    // faces Open3D then ear-clipped into a SEGV).
    for (const char c : line)
      if ((static_cast<unsigned char>(c) < 0x20 && c != '\t') || c == 0x7f)
        return BadHeader(path, "header line " + std::to_string(line_number) + " has a control character in it");
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    // Open3D's parser (RPly) reads the header word by word, across lines: a
    // line with more words than its keyword takes would declare to it what
    // this check never saw (ply_fuzz: "element face 1<TAB>property list ...").
    const auto nothing_more = [&] {
      std::string word;
      return !(words >> word);
    };
    const auto extra_words = [&] {
      return BadHeader(path, "header line " + std::to_string(line_number) + " has other words than a '" + keyword +
                                 "' line takes");
    };
    if (first) {
      if (keyword != "ply") return BadHeader(path, "does not start with \"ply\"");
      if (!nothing_more()) return extra_words();
      first = false;
      continue;
    }
    if (keyword == "format") {
      words >> format;
      if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
        return BadHeader(path, "unknown PLY format '" + format + "'");
      std::string version;
      words >> version;
      if (version.empty() || !nothing_more()) return extra_words();
    } else if (keyword == "element") {
      PlyElement element;
      std::string count;
      words >> element.name >> count;
      if (element.name.empty() || count.empty() || count.size() > 19 ||
          count.find_first_not_of("0123456789") != std::string::npos)
        return BadHeader(path, "bad element count in header line " + std::to_string(line_number));
      if (!nothing_more()) return extra_words();
      element.count = std::stoull(count);
      for (const PlyElement& earlier : elements)
        if (earlier.name == element.name)
          return BadHeader(path, "header line " + std::to_string(line_number) + " declares the element '" +
                                     element.name + "' a second time");
      elements.push_back(element);
    } else if (keyword == "property") {
      if (elements.empty())
        return BadHeader(path, "header line " + std::to_string(line_number) + " has a property before any element");
      std::string type;
      words >> type;
      std::string name;
      if (type == "list") {
        std::string count_type, item_type;
        words >> count_type >> item_type >> name;
        if (PlyTypeBytes(count_type) == 0 || PlyTypeBytes(item_type) == 0)
          return BadHeader(path, "unknown property type in header line " + std::to_string(line_number));
        if (count_type.rfind("float", 0) == 0 || count_type == "double")
          return BadHeader(path, "header line " + std::to_string(line_number) + " gives a list a " + count_type +
                                     " length (lengths are integers)");
        elements.back().min_row_bytes += PlyTypeBytes(count_type);
      } else {
        words >> name;
        if (PlyTypeBytes(type) == 0)
          return BadHeader(path, "unknown property type in header line " + std::to_string(line_number));
        elements.back().min_row_bytes += PlyTypeBytes(type);
      }
      if (name.empty() || !nothing_more()) return extra_words();
      elements.back().values += 1;
    } else if (keyword == "end_header") {
      if (!nothing_more()) return extra_words();
      ended = true;
    } else if (keyword != "comment" && keyword != "obj_info" && !keyword.empty()) {
      std::string shown = line.substr(0, 40);
      for (char& c : shown)
        if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) c = '?';
      return BadHeader(path, "header line " + std::to_string(line_number) + " ('" + shown +
                                 "') is not a PLY header line, and no end_header came before it");
    }
  }
  if (first) return BadHeader(path, "is empty");
  if (!ended)
    return BadHeader(path, std::string("the header has no end_header") +
                               (head.size() == kMaxHeaderBytes ? " in its first 1 MiB" : ""));
  if (format.empty()) return BadHeader(path, "the header has no format line");
  const uint64_t body = file_size > header_bytes ? file_size - header_bytes : 0;
  const bool ascii = format == "ascii";
  // What the body must hold at least: binary rows their fixed bytes, ascii
  // rows one character and one separator per value (the last may end the file).
  const uint64_t available = body + (ascii ? 1 : 0);
  uint64_t needed = 0;  // by the elements before, <= available
  for (const PlyElement& e : elements) {
    const uint64_t row = ascii ? 2 * e.values : e.min_row_bytes;
    // A row without properties takes no bytes, but nobody writes many of
    // them, and the reader still walks every one (ply_fuzz: 1.9e9 empty faces
    // took seconds; fixtures/fuzz/ply/regressions/empty_rows_1909405557.ply).
    constexpr uint64_t kMaxEmptyRows = uint64_t{1} << 16;
    const bool too_many = row == 0 ? e.count > kMaxEmptyRows : e.count > (available - needed) / row;
    if (too_many)
      return Status(StatusCode::kCorrupt,
                    path + ": the header declares " + std::to_string(e.count) + " " + e.name + " elements (" +
                        (row == 0 ? std::string("rows without properties")
                                  : "at least " + std::to_string(row) + " bytes each") +
                        ") but the file holds only " + std::to_string(body) + " bytes after its " +
                        std::to_string(header_bytes) + "-byte header" + (needed ? " and the elements before" : "") +
                        "; the file is truncated or damaged: rerun the step that wrote it");
    needed += e.count * row;
  }
  return Status::Ok();
}

StatusOr<open3d::geometry::PointCloud> ReadCloudPly(const std::string& path) {
  // Open3D allocates what the header declares: check it against the file first.
  VS_RETURN_IF_ERROR(CheckPlyHeader(path));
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

namespace {

// One property of a PLY element, as the header declares it.
struct PlyProperty {
  std::string name;
  std::string type;        // scalar type, or the item type of a list
  std::string count_type;  // non-empty for a list
};
struct PlyBodyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

// Reads one value of PLY scalar `type` from `in` (binary: `big_endian` bytes;
// ascii: one token); false at the end of the data or on a bad token.
bool ReadPlyValue(std::istream& in, bool ascii, bool big_endian, const std::string& type, double* value) {
  if (ascii) return static_cast<bool>(in >> *value);
  const uint64_t n = PlyTypeBytes(type);
  unsigned char b[8] = {};
  if (n == 0 || !in.read(reinterpret_cast<char*>(b), static_cast<std::streamsize>(n))) return false;
  if (big_endian) std::reverse(b, b + n);
  const auto as = [&b](auto v) {
    std::memcpy(&v, b, sizeof(v));
    return static_cast<double>(v);
  };
  if (type == "char" || type == "int8") *value = as(int8_t{});
  else if (type == "uchar" || type == "uint8") *value = as(uint8_t{});
  else if (type == "short" || type == "int16") *value = as(int16_t{});
  else if (type == "ushort" || type == "uint16") *value = as(uint16_t{});
  else if (type == "int" || type == "int32") *value = as(int32_t{});
  else if (type == "uint" || type == "uint32") *value = as(uint32_t{});
  else if (type == "float" || type == "float32") *value = as(float{});
  else *value = as(double{});
  return true;
}

// Open3D 0.16's PLY mesh reader ear-clips every face that is not a triangle
// and indexes the vertices without checking: a face with fewer than three
// vertex indices, or an index outside the vertices, crashes it (found by
// tests/fuzz/ply_fuzz). Walks the body up to the face element and refuses
// those faces (kCorrupt naming the file and the face). Runs after
// CheckPlyHeader, so the header is well-formed and the counts fit the file.
Status CheckPlyFaces(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kIoError, path + ": cannot open");
  std::string line, format;
  std::vector<PlyBodyElement> elements;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "end_header") break;
    if (keyword == "format") {
      words >> format;
    } else if (keyword == "element") {
      PlyBodyElement e;
      words >> e.name >> e.count;
      elements.push_back(e);
    } else if (keyword == "property" && !elements.empty()) {
      PlyProperty p;
      words >> p.type;
      if (p.type == "list") words >> p.count_type >> p.type;
      words >> p.name;
      elements.back().properties.push_back(p);
    }
  }
  const bool ascii = format == "ascii", big_endian = format == "binary_big_endian";
  uint64_t vertices = 0;
  const auto bad = [&path](const std::string& what) {
    return Status(StatusCode::kCorrupt, path + ": " + what + "; rerun the step that wrote it");
  };
  for (const PlyBodyElement& e : elements) {
    const bool faces = e.name == "face";
    if (e.name == "vertex") vertices = e.count;
    for (uint64_t row = 0; row < e.count; ++row) {
      for (const PlyProperty& p : e.properties) {
        double value = 0.0;
        if (p.count_type.empty()) {
          if (!ReadPlyValue(in, ascii, big_endian, p.type, &value)) return bad("the data ends inside element " + e.name);
          continue;
        }
        double count = 0.0;
        // At most 2^32 - 1 (a uint list length; ply_fuzz: a float length of
        // 1e27 overflowed the loop's integer).
        if (!ReadPlyValue(in, ascii, big_endian, p.count_type, &count) || !(count >= 0.0 && count <= 4294967295.0) ||
            count != std::floor(count))
          return bad("element " + e.name + " " + std::to_string(row) + " has no valid list length");
        const bool indices = faces && (p.name == "vertex_indices" || p.name == "vertex_index");
        if (indices && count < 3.0)
          return bad("face " + std::to_string(row) + " has " + std::to_string(static_cast<int>(count)) +
                     " vertex indices (a face needs at least 3)");
        for (uint64_t k = 0; k < static_cast<uint64_t>(count); ++k) {
          if (!ReadPlyValue(in, ascii, big_endian, p.type, &value)) return bad("the data ends inside element " + e.name);
          if (indices && !(value >= 0.0 && value < static_cast<double>(vertices)))
            return bad("face " + std::to_string(row) + " names vertex " + std::to_string(static_cast<long long>(value)) +
                       " of " + std::to_string(vertices));
        }
      }
    }
    if (faces) break;  // nothing after the faces reaches Open3D's triangles
  }
  return Status::Ok();
}

}  // namespace

StatusOr<open3d::geometry::TriangleMesh> ReadMeshPly(const std::string& path) {
  VS_RETURN_IF_ERROR(CheckPlyHeader(path));
  VS_RETURN_IF_ERROR(CheckPlyFaces(path));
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
