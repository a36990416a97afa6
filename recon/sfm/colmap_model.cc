#include "recon/sfm/colmap_model.h"

#include "capture/durable_file.h"

#include "recon/sfm/colmap_database.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <sstream>

namespace viewsphere {

namespace fs = std::filesystem;

namespace {

// Little-endian binary reader over a whole file, with bounds checks that
// name the file and offset instead of reading past the end.
class BinaryReader {
 public:
  BinaryReader(std::string path, std::vector<char> data) : path_(std::move(path)), data_(std::move(data)) {}
  template <typename T>
  bool Read(T* value) {
    if (pos_ + sizeof(T) > data_.size()) return Fail("unexpected end of file");
    std::memcpy(value, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool ReadString(std::string* s) {
    size_t end = pos_;
    while (end < data_.size() && data_[end] != '\0') ++end;
    if (end >= data_.size()) return Fail("unterminated image name");
    s->assign(data_.data() + pos_, end - pos_);
    pos_ = end + 1;
    return true;
  }
  bool Fail(const std::string& what) {
    if (error_.empty()) error_ = path_ + ": " + what + " at byte " + std::to_string(pos_);
    return false;
  }
  bool AtEnd() const { return pos_ == data_.size(); }
  // Guards element counts against absurd values from a damaged file.
  bool CheckCount(uint64_t count, size_t min_bytes_each) {
    if (min_bytes_each > 0 && count > (data_.size() - pos_) / min_bytes_each)
      return Fail("count " + std::to_string(count) + " larger than the file can hold");
    return true;
  }
  const std::string& error() const { return error_; }

 private:
  std::string path_;
  std::vector<char> data_;
  size_t pos_ = 0;
  std::string error_;
};

StatusOr<std::vector<char>> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kNotFound, "cannot open " + path);
  return std::vector<char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

Status Corrupt(const std::string& message) {
  return Status(StatusCode::kCorrupt, message + "; re-export the model with `colmap model_converter`");
}

// `name` with control characters (and backslashes) escaped, for messages.
std::string Printable(const std::string& name) {
  std::string out;
  for (unsigned char c : name) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c < 0x20 || c == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\x%02x", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

// Image names are paths relative to the session's image folders; consumers
// join them to SESSION/shots, SESSION/dense/images, EXPORT/images. A name
// that is empty, absolute, climbs with "..", or holds a NUL or another control
// character would lead them outside the session: kCorrupt naming the file.
Status CheckImageName(const std::string& path, image_id_t image_id, const std::string& name) {
  std::string why;
  if (name.empty()) {
    why = "is empty";
  } else if (name.find('\0') != std::string::npos) {
    why = "contains a NUL byte";
  } else if (std::any_of(name.begin(), name.end(),
                         [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; })) {
    why = "contains a control character";
  } else if (name.front() == '/') {
    why = "is an absolute path";
  } else {
    for (const fs::path& part : fs::path(name))
      if (part == "..") why = "climbs out of the image folder with '..'";
  }
  if (why.empty()) return Status::Ok();
  return Status(StatusCode::kCorrupt, path + ": image " + std::to_string(image_id) + " '" + Printable(name) + "' " +
                                          why + "; image names must be paths relative to the image folder (as " +
                                          "\"0001.jpg\" or \"left/0001.jpg\"): rename the image in the model " +
                                          "(`colmap model_converter --output_type TXT`, edit images.txt) or rebuild it");
}

// A reader of the binary file at `path` positioned after its record count,
// which is checked against what the file can hold (`min_record_bytes` each).
StatusOr<BinaryReader> OpenRecords(const std::string& path, size_t min_record_bytes, uint64_t* count) {
  StatusOr<std::vector<char>> data = ReadFile(path);
  if (!data.ok()) return data.status();
  BinaryReader r(path, std::move(*data));
  if (!r.Read(count) || !r.CheckCount(*count, min_record_bytes)) return Corrupt(r.error());
  return r;
}

// kCorrupt naming the file and image when the stored quaternion is not a
// rotation (norm further from 1 than the options allow, or not finite).
Status CheckQuaternion(const std::string& path, image_id_t image_id, const std::string& name, const double q[4],
                       const ModelReadOptions& options) {
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::isfinite(norm) && norm > 0.0 && std::abs(norm - 1.0) <= options.max_quaternion_norm_error)
    return Status::Ok();
  char text[64];
  std::snprintf(text, sizeof(text), "%.9g", norm);
  return Status(StatusCode::kCorrupt, path + ": image " + std::to_string(image_id) + " '" + Printable(name) +
                                          "' has a quaternion of norm " + text +
                                          ", which is not a rotation (QW QX QY QZ must be a unit quaternion); "
                                          "fix its pose or re-export the model");
}

StatusOr<SparseModel> ReadBinary(const std::string& dir, const ModelReadOptions& options) {
  SparseModel model;
  {
    uint64_t n = 0;
    StatusOr<BinaryReader> records = OpenRecords(dir + "/cameras.bin", 24, &n);
    if (!records.ok()) return records.status();
    BinaryReader& r = *records;
    for (uint64_t i = 0; i < n; ++i) {
      ModelCamera cam;
      int32_t model_id = 0;
      uint64_t width = 0, height = 0;
      if (!r.Read(&cam.camera_id) || !r.Read(&model_id) || !r.Read(&width) || !r.Read(&height))
        return Corrupt(r.error());
      std::string name = ColmapCameraModelName(model_id);
      if (name.empty()) {
        r.Fail("unknown camera model id " + std::to_string(model_id));
        return Corrupt(r.error());
      }
      cam.intrinsics.model = name;
      cam.intrinsics.width = static_cast<int>(width);
      cam.intrinsics.height = static_cast<int>(height);
      cam.intrinsics.params.resize(ColmapCameraModelNumParams(model_id));
      for (double& p : cam.intrinsics.params)
        if (!r.Read(&p)) return Corrupt(r.error());
      cam.intrinsics.source = "colmap";
      model.cameras[cam.camera_id] = std::move(cam);
    }
  }
  {
    uint64_t n = 0;
    StatusOr<BinaryReader> records = OpenRecords(dir + "/images.bin", 64, &n);
    if (!records.ok()) return records.status();
    BinaryReader& r = *records;
    for (uint64_t i = 0; i < n; ++i) {
      ModelImage image;
      double q[4], t[3];
      if (!r.Read(&image.image_id)) return Corrupt(r.error());
      for (double& v : q)
        if (!r.Read(&v)) return Corrupt(r.error());
      for (double& v : t)
        if (!r.Read(&v)) return Corrupt(r.error());
      uint64_t num_points2D = 0;
      if (!r.Read(&image.camera_id) || !r.ReadString(&image.name) || !r.Read(&num_points2D) ||
          !r.CheckCount(num_points2D, 24))
        return Corrupt(r.error());
      VS_RETURN_IF_ERROR(CheckImageName(dir + "/images.bin", image.image_id, image.name));
      VS_RETURN_IF_ERROR(CheckQuaternion(dir + "/images.bin", image.image_id, image.name, q, options));
      image.cam_from_world = Rigid3d(Eigen::Quaterniond(q[0], q[1], q[2], q[3]), Eigen::Vector3d(t[0], t[1], t[2]));
      image.points2D.resize(num_points2D);
      for (ModelPoint2D& p : image.points2D) {
        if (!r.Read(&p.xy.x()) || !r.Read(&p.xy.y()) || !r.Read(&p.point3D_id)) return Corrupt(r.error());
      }
      model.images[image.image_id] = std::move(image);
    }
  }
  std::error_code ec;
  if (options.points3D_optional && !fs::exists(dir + "/points3D.bin", ec)) return model;
  {
    uint64_t n = 0;
    StatusOr<BinaryReader> records = OpenRecords(dir + "/points3D.bin", 43, &n);
    if (!records.ok()) return records.status();
    BinaryReader& r = *records;
    for (uint64_t i = 0; i < n; ++i) {
      ModelPoint3D p;
      uint64_t track_length = 0;
      if (!r.Read(&p.point3D_id) || !r.Read(&p.xyz.x()) || !r.Read(&p.xyz.y()) || !r.Read(&p.xyz.z()) ||
          !r.Read(&p.rgb[0]) || !r.Read(&p.rgb[1]) || !r.Read(&p.rgb[2]) || !r.Read(&p.error) ||
          !r.Read(&track_length) || !r.CheckCount(track_length, 8))
        return Corrupt(r.error());
      p.track.resize(track_length);
      for (TrackElement& e : p.track)
        if (!r.Read(&e.image_id) || !r.Read(&e.point2D_idx)) return Corrupt(r.error());
      model.points3D[p.point3D_id] = std::move(p);
    }
  }
  return model;
}

// Next non-comment, non-empty line of a text model file.
bool NextDataLine(std::istream& in, std::string* line, int* line_number) {
  while (std::getline(in, *line)) {
    ++*line_number;
    size_t first = line->find_first_not_of(" \t\r");
    if (first == std::string::npos || (*line)[first] == '#') continue;
    return true;
  }
  return false;
}

// Calls `parse` with the fields of each data line of the text model file at
// `path`, the file itself (for a record that spans two lines) and the line
// number; the first non-OK Status it returns ends the read.
Status ForEachDataLine(const std::string& path,
                       const std::function<Status(std::istringstream& fields, std::istream& in, int& line)>& parse) {
  std::ifstream in(path);
  if (!in) return Status(StatusCode::kNotFound, "cannot open " + path);
  std::string line;
  int n = 0;
  while (NextDataLine(in, &line, &n)) {
    std::istringstream fields(line);
    VS_RETURN_IF_ERROR(parse(fields, in, n));
  }
  return Status::Ok();
}

StatusOr<SparseModel> ReadText(const std::string& dir, const ModelReadOptions& options) {
  SparseModel model;
  auto bad = [](const std::string& path, int line) {
    return Corrupt(path + ": cannot parse line " + std::to_string(line));
  };
  const std::string cameras_path = dir + "/cameras.txt";
  VS_RETURN_IF_ERROR(ForEachDataLine(cameras_path, [&](std::istringstream& s, std::istream&, int& n) -> Status {
    ModelCamera cam;
    if (!(s >> cam.camera_id >> cam.intrinsics.model >> cam.intrinsics.width >> cam.intrinsics.height))
      return bad(cameras_path, n);
    const int id = ColmapCameraModelId(cam.intrinsics.model);
    if (id < 0)
      return Corrupt(cameras_path + ": unknown camera model '" + cam.intrinsics.model + "' on line " +
                     std::to_string(n));
    cam.intrinsics.params.resize(ColmapCameraModelNumParams(id));
    for (double& p : cam.intrinsics.params)
      if (!(s >> p)) return bad(cameras_path, n);
    cam.intrinsics.source = "colmap";
    model.cameras[cam.camera_id] = std::move(cam);
    return Status::Ok();
  }));
  const std::string images_path = dir + "/images.txt";
  VS_RETURN_IF_ERROR(ForEachDataLine(images_path, [&](std::istringstream& s, std::istream& in, int& n) -> Status {
    ModelImage image;
    double qw, qx, qy, qz, tx, ty, tz;
    if (!(s >> image.image_id >> qw >> qx >> qy >> qz >> tx >> ty >> tz >> image.camera_id))
      return bad(images_path, n);
    // The name is the rest of the line (it may hold spaces, not leading ones).
    s >> std::ws;
    std::getline(s, image.name);
    while (!image.name.empty() && (image.name.back() == '\r' || image.name.back() == ' ')) image.name.pop_back();
    VS_RETURN_IF_ERROR(CheckImageName(images_path + " line " + std::to_string(n), image.image_id, image.name));
    const double q[4] = {qw, qx, qy, qz};
    VS_RETURN_IF_ERROR(
        CheckQuaternion(images_path + " line " + std::to_string(n), image.image_id, image.name, q, options));
    image.cam_from_world = Rigid3d(Eigen::Quaterniond(qw, qx, qy, qz), Eigen::Vector3d(tx, ty, tz));
    // The points line follows directly and may be empty, so read it raw.
    std::string points_line;
    if (!std::getline(in, points_line)) return bad(images_path, n + 1);
    ++n;
    std::istringstream p(points_line);
    double x, y;
    long long id;
    while (p >> x >> y >> id) {
      ModelPoint2D point;
      point.xy = Eigen::Vector2d(x, y);
      point.point3D_id = id < 0 ? kInvalidPoint3DId : static_cast<point3D_id_t>(id);
      image.points2D.push_back(point);
    }
    if (!p.eof()) return bad(images_path, n);
    model.images[image.image_id] = std::move(image);
    return Status::Ok();
  }));
  const std::string points_path = dir + "/points3D.txt";
  std::error_code ec;
  if (options.points3D_optional && !fs::exists(points_path, ec)) return model;
  VS_RETURN_IF_ERROR(ForEachDataLine(points_path, [&](std::istringstream& s, std::istream&, int& n) -> Status {
    ModelPoint3D point;
    int r, g, b;
    if (!(s >> point.point3D_id >> point.xyz.x() >> point.xyz.y() >> point.xyz.z() >> r >> g >> b >> point.error))
      return bad(points_path, n);
    point.rgb[0] = static_cast<uint8_t>(r);
    point.rgb[1] = static_cast<uint8_t>(g);
    point.rgb[2] = static_cast<uint8_t>(b);
    TrackElement e;
    while (s >> e.image_id >> e.point2D_idx) point.track.push_back(e);
    if (!s.eof()) return bad(points_path, n);
    model.points3D[point.point3D_id] = std::move(point);
    return Status::Ok();
  }));
  return model;
}

template <typename T>
void Put(std::string* out, const T& value) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(T));
}

Status WriteFileAtomically(const std::string& path, const std::string& contents) {
  return WriteFileDurably(path, std::string_view(contents));
}

std::string FormatDouble(double v) {
  std::ostringstream s;
  s << std::setprecision(17) << v;
  return s.str();
}

}  // namespace

const ModelImage* SparseModel::FindImageByName(const std::string& name) const {
  for (const auto& [id, image] : images)
    if (image.name == name) return &image;
  return nullptr;
}

Status SparseModel::Validate() const {
  for (const auto& [id, image] : images) {
    if (!cameras.count(image.camera_id))
      return Status(StatusCode::kCorrupt, "image " + image.name + " refers to missing camera " + std::to_string(image.camera_id));
  }
  for (const auto& [id, point] : points3D) {
    for (const TrackElement& e : point.track) {
      auto it = images.find(e.image_id);
      if (it == images.end())
        return Status(StatusCode::kCorrupt, "point " + std::to_string(id) + " refers to missing image " + std::to_string(e.image_id));
      if (e.point2D_idx >= it->second.points2D.size() || it->second.points2D[e.point2D_idx].point3D_id != id)
        return Status(StatusCode::kCorrupt, "point " + std::to_string(id) + " track element disagrees with image " +
                                                it->second.name + " observation " + std::to_string(e.point2D_idx));
    }
  }
  return Status::Ok();
}

Status ModelReadOptions::Check() const {
  if (!(max_quaternion_norm_error >= 0.0))
    return Status(StatusCode::kInvalidArgument, "max_quaternion_norm_error must be >= 0");
  return Status::Ok();
}

StatusOr<SparseModel> ReadSparseModel(const std::string& dir, const ModelReadOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return Status(StatusCode::kNotFound, "no model directory " + dir + "; run replay or capture first");
  if (fs::exists(dir + "/cameras.bin", ec)) return ReadBinary(dir, options);
  if (fs::exists(dir + "/cameras.txt", ec)) return ReadText(dir, options);
  return Status(StatusCode::kNotFound, dir + " holds no COLMAP model (cameras.bin or cameras.txt)");
}

Status WriteSparseModel(const SparseModel& model, const std::string& dir, ModelFormat format) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return Status(StatusCode::kIoError, "cannot create " + dir + ": " + ec.message());
  for (const auto& [id, cam] : model.cameras) {
    int model_id = ColmapCameraModelId(cam.intrinsics.model);
    if (model_id < 0 || static_cast<int>(cam.intrinsics.params.size()) != ColmapCameraModelNumParams(model_id))
      return Status(StatusCode::kInvalidArgument, "camera " + std::to_string(id) + " has model " +
                                                      cam.intrinsics.model + " with " +
                                                      std::to_string(cam.intrinsics.params.size()) + " parameters");
  }
  std::string cameras, images, points;
  if (format == ModelFormat::kBinary) {
    Put(&cameras, static_cast<uint64_t>(model.cameras.size()));
    for (const auto& [id, cam] : model.cameras) {
      Put(&cameras, id);
      Put(&cameras, static_cast<int32_t>(ColmapCameraModelId(cam.intrinsics.model)));
      Put(&cameras, static_cast<uint64_t>(cam.intrinsics.width));
      Put(&cameras, static_cast<uint64_t>(cam.intrinsics.height));
      for (double p : cam.intrinsics.params) Put(&cameras, p);
    }
    Put(&images, static_cast<uint64_t>(model.images.size()));
    for (const auto& [id, image] : model.images) {
      const Eigen::Quaterniond& q = image.cam_from_world.rotation;
      const Eigen::Vector3d& t = image.cam_from_world.translation;
      Put(&images, id);
      for (double v : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()}) Put(&images, v);
      Put(&images, image.camera_id);
      images.append(image.name);
      images.push_back('\0');
      Put(&images, static_cast<uint64_t>(image.points2D.size()));
      for (const ModelPoint2D& p : image.points2D) {
        Put(&images, p.xy.x());
        Put(&images, p.xy.y());
        Put(&images, p.point3D_id);
      }
    }
    Put(&points, static_cast<uint64_t>(model.points3D.size()));
    for (const auto& [id, p] : model.points3D) {
      Put(&points, id);
      for (double v : {p.xyz.x(), p.xyz.y(), p.xyz.z()}) Put(&points, v);
      for (uint8_t c : p.rgb) Put(&points, c);
      Put(&points, p.error);
      Put(&points, static_cast<uint64_t>(p.track.size()));
      for (const TrackElement& e : p.track) {
        Put(&points, e.image_id);
        Put(&points, e.point2D_idx);
      }
    }
    VS_RETURN_IF_ERROR(WriteFileAtomically(dir + "/cameras.bin", cameras));
    VS_RETURN_IF_ERROR(WriteFileAtomically(dir + "/images.bin", images));
    return WriteFileAtomically(dir + "/points3D.bin", points);
  }
  std::ostringstream c, im, pt;
  c << "# Camera list with one line of data per camera:\n"
       "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    << "# Number of cameras: " << model.cameras.size() << "\n";
  for (const auto& [id, cam] : model.cameras) {
    c << id << ' ' << cam.intrinsics.model << ' ' << cam.intrinsics.width << ' ' << cam.intrinsics.height;
    for (double p : cam.intrinsics.params) c << ' ' << FormatDouble(p);
    c << '\n';
  }
  im << "# Image list with two lines of data per image:\n"
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
        "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
     << "# Number of images: " << model.images.size() << "\n";
  for (const auto& [id, image] : model.images) {
    const Eigen::Quaterniond& q = image.cam_from_world.rotation;
    const Eigen::Vector3d& t = image.cam_from_world.translation;
    im << id;
    for (double v : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()}) im << ' ' << FormatDouble(v);
    im << ' ' << image.camera_id << ' ' << image.name << '\n';
    bool first = true;
    for (const ModelPoint2D& p : image.points2D) {
      if (!first) im << ' ';
      first = false;
      im << FormatDouble(p.xy.x()) << ' ' << FormatDouble(p.xy.y()) << ' '
         << (p.point3D_id == kInvalidPoint3DId ? std::string("-1") : std::to_string(p.point3D_id));
    }
    im << '\n';
  }
  pt << "# 3D point list with one line of data per point:\n"
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
     << "# Number of points: " << model.points3D.size() << "\n";
  for (const auto& [id, p] : model.points3D) {
    pt << id << ' ' << FormatDouble(p.xyz.x()) << ' ' << FormatDouble(p.xyz.y()) << ' ' << FormatDouble(p.xyz.z())
       << ' ' << int(p.rgb[0]) << ' ' << int(p.rgb[1]) << ' ' << int(p.rgb[2]) << ' ' << FormatDouble(p.error);
    for (const TrackElement& e : p.track) pt << ' ' << e.image_id << ' ' << e.point2D_idx;
    pt << '\n';
  }
  VS_RETURN_IF_ERROR(WriteFileAtomically(dir + "/cameras.txt", c.str()));
  VS_RETURN_IF_ERROR(WriteFileAtomically(dir + "/images.txt", im.str()));
  return WriteFileAtomically(dir + "/points3D.txt", pt.str());
}

}  // namespace viewsphere
