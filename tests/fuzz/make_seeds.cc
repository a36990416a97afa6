// Writes the seed corpora of the fuzz harnesses (fixtures/fuzz/<name>/) with
// the project's own writers, so the seeds are what viewsphere makes and
// reads: tiny images with and without EXIF, a session's session.json and
// journal.jsonl, edit lists, COLMAP models (text and binary), PLY clouds and
// meshes. Run by fixtures/fuzz/make_seeds.sh:
//   fuzz_make_seeds OUT_DIR   (OUT_DIR = fixtures/fuzz)
// It also writes the one authored regression input (exif/regressions/);
// the other regressions/ files are the fuzzers' finds and are kept.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/PointCloudIO.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "capture/exif.h"
#include "capture/session_store.h"
#include "capture/status.h"
#include "recon/cloud/edits.h"
#include "recon/cloud/ply.h"
#include "recon/sfm/colmap_model.h"

namespace fs = std::filesystem;
using namespace viewsphere;

namespace {

std::string out_dir;

void Write(const std::string& harness, const std::string& name, const std::string& bytes) {
  const fs::path dir = fs::path(out_dir) / harness;
  fs::create_directories(dir);
  std::ofstream out(dir / name, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  VS_CHECK_MSG(out.good(), (dir / name).string());
  std::printf("%s/%s: %zu bytes\n", harness.c_str(), name.c_str(), bytes.size());
}
void Write(const std::string& harness, const std::string& name, const std::vector<uint8_t>& bytes) {
  Write(harness, name, std::string(bytes.begin(), bytes.end()));
}
std::string ReadAll(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  VS_CHECK_MSG(in.good(), path.string());
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}
void Ok(const Status& status) { VS_CHECK_MSG(status.ok(), status.message()); }

// A small picture with some structure (so the JPEG has real scan data).
cv::Mat Picture(int width, int height) {
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(200, 180, 160));
  cv::circle(image, {width / 2, height / 2}, std::min(width, height) / 3, cv::Scalar(30, 60, 220), -1);
  cv::line(image, {0, 0}, {width - 1, height - 1}, cv::Scalar(0, 0, 0), 1);
  return image;
}
std::vector<uint8_t> Encode(const std::string& ext, const cv::Mat& image, const std::vector<int>& params = {}) {
  std::vector<uint8_t> out;
  VS_CHECK(cv::imencode(ext, image, out, params));
  return out;
}

ExifInfo FullExif() {
  ExifInfo exif;
  exif.make = "viewsphere";
  exif.model = "fuzz seed";
  exif.focal_length_mm = 4.5;
  exif.focal_plane_x_resolution = 500.0;
  exif.focal_plane_y_resolution = 500.0;
  exif.focal_plane_resolution_unit = 4;
  exif.subject_distance_m = 0.75;
  exif.datetime_original = "2026:01:01 12:00:00";
  exif.pixel_x_dimension = 16;
  exif.pixel_y_dimension = 12;
  exif.exposure_time_s = 0.01;
  exif.iso = 200;
  return exif;
}

void ExifSeeds() {
  std::vector<uint8_t> jpeg = Encode(".jpg", Picture(16, 12), {cv::IMWRITE_JPEG_QUALITY, 50});
  Write("exif", "no_exif.jpg", jpeg);
  Ok(WriteExifToBuffer(FullExif(), &jpeg, "full_exif.jpg"));
  Write("exif", "full_exif.jpg", jpeg);
  ExifInfo focal35;
  focal35.focal_length_35mm = 28;
  focal35.make = "viewsphere";
  std::vector<uint8_t> jpeg35 = Encode(".jpg", Picture(8, 8), {cv::IMWRITE_JPEG_QUALITY, 30});
  Ok(WriteExifToBuffer(focal35, &jpeg35, "focal35.jpg"));
  Write("exif", "focal35.jpg", jpeg35);
  Write("exif", "tiny.png", Encode(".png", Picture(8, 8)));
}

void ImageHeaderSeeds() {
  const cv::Mat picture = Picture(16, 12);
  Write("image_header", "baseline.jpg", Encode(".jpg", picture, {cv::IMWRITE_JPEG_QUALITY, 40}));
  Write("image_header", "progressive.jpg",
        Encode(".jpg", picture, {cv::IMWRITE_JPEG_QUALITY, 40, cv::IMWRITE_JPEG_PROGRESSIVE, 1}));
  Write("image_header", "restart.jpg",
        Encode(".jpg", picture, {cv::IMWRITE_JPEG_QUALITY, 40, cv::IMWRITE_JPEG_RST_INTERVAL, 1}));
  cv::Mat grey;
  cv::cvtColor(picture, grey, cv::COLOR_BGR2GRAY);
  Write("image_header", "grey.jpg", Encode(".jpg", grey, {cv::IMWRITE_JPEG_QUALITY, 40}));
  Write("image_header", "tiny.png", Encode(".png", picture));
  Write("image_header", "tiny.tiff", Encode(".tiff", Picture(4, 3)));
  Write("image_header", "tiny.bmp", Encode(".bmp", Picture(4, 3)));
  Write("image_header", "tiny.ppm", Encode(".ppm", Picture(4, 3)));
  Write("image_header", "tiny.pgm", Encode(".pgm", grey(cv::Rect(0, 0, 4, 3)).clone()));
}

void SessionSeeds() {
  const fs::path dir = fs::temp_directory_path() / ("viewsphere-fuzz-seeds-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  SessionHeader header;
  header.camera.uri = "folder:/data/ring";
  header.camera.backend = "folder";
  header.camera.model = "ring";
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 16;
  k.height = 12;
  k.params = {20.0, 20.0, 8.0, 6.0};
  k.source = "user";
  header.intrinsics = k;
  header.locked_controls["exposure_us"] = int64_t{10000};
  header.locked_controls["auto_white_balance"] = false;
  SessionStoreOptions options;
  options.checkpoint_every = 100;  // the journal keeps entries the manifest has not seen
  StatusOr<std::unique_ptr<SessionStore>> store = SessionStore::Create(dir.string(), header, options);
  Ok(store.status());
  ShotInput shot;
  shot.image = Picture(16, 12);
  shot.timestamp_ns = 1000;
  shot.source_name = "frame_001.jpg";
  shot.source_exif = FullExif();
  Ok((*store)->AddShot(shot));
  shot.timestamp_ns = 2000;
  shot.source_name = "frame_002.jpg";
  shot.subject_distance_m = 0.8;
  Ok((*store)->AddShot(shot));
  Ok((*store)->UpdateShotStatus(1, ShotStatus::kRegistered, ""));
  Ok((*store)->Checkpoint());  // session.json with both shots
  Ok((*store)->UpdateShotStatus(2, ShotStatus::kFailed, "too few matches"));
  Write("session_json", "two_shots.json", ReadAll(dir / "session.json"));
  Write("journal", "four_entries.jsonl", ReadAll(dir / "journal.jsonl"));
  store->reset();
  fs::remove_all(dir);
}

void EditSeeds() {
  DeletePlaneEdit plane;
  plane.plane = Eigen::Vector4d(0.0, 0.0, 1.0, -0.1);
  plane.distance = 0.01;
  plane.below = true;
  PolygonEdit polygon;
  polygon.image_name = "0001.jpg";
  polygon.polygon_px = {{1.0, 1.0}, {10.0, 1.5}, {8.0, 9.0}};
  PolygonEdit keep = polygon;
  keep.keep_inside = true;
  DeleteBoxEdit box;
  box.center = Eigen::Vector3d(0.1, 0.2, 0.3);
  box.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  box.half_size = Eigen::Vector3d(0.5, 0.25, 0.125);
  AutomaticEdit automatic;
  Write("edits", "all_kinds.json", EditListToJson({plane, polygon, keep, box, automatic}));
  Write("edits", "box.json", EditListToJson({box}));
  Write("edits", "empty.json", EditListToJson({}));
}

SparseModel SmallModel() {
  SparseModel model;
  ModelCamera pinhole;
  pinhole.camera_id = 1;
  pinhole.intrinsics.model = "PINHOLE";
  pinhole.intrinsics.width = 16;
  pinhole.intrinsics.height = 12;
  pinhole.intrinsics.params = {20.0, 21.0, 8.0, 6.0};
  ModelCamera radial;
  radial.camera_id = 2;
  radial.intrinsics.model = "SIMPLE_RADIAL";
  radial.intrinsics.width = 16;
  radial.intrinsics.height = 12;
  radial.intrinsics.params = {20.0, 8.0, 6.0, 0.01};
  model.cameras[1] = pinhole;
  model.cameras[2] = radial;
  for (image_id_t id : {1u, 2u}) {
    ModelImage image;
    image.image_id = id;
    image.camera_id = id;
    image.name = id == 1 ? "0001.jpg" : "left/0002.jpg";
    image.cam_from_world = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * id, Eigen::Vector3d::UnitY())),
                                   Eigen::Vector3d(0.1 * id, 0.0, 1.0));
    for (point3D_id_t p : {1u, 2u}) {
      ModelPoint2D point;
      point.xy = Eigen::Vector2d(3.0 + p, 4.0 + id);
      point.point3D_id = p;
      image.points2D.push_back(point);
    }
    image.points2D.push_back(ModelPoint2D{Eigen::Vector2d(1.5, 2.5), kInvalidPoint3DId});
    model.images[id] = image;
  }
  for (point3D_id_t p : {1u, 2u}) {
    ModelPoint3D point;
    point.point3D_id = p;
    point.xyz = Eigen::Vector3d(0.1 * p, -0.2, 0.3);
    point.rgb[0] = 200;
    point.rgb[1] = 100;
    point.rgb[2] = static_cast<uint8_t>(50 * p);
    point.error = 0.5;
    point.track = {TrackElement{1, static_cast<uint32_t>(p - 1)}, TrackElement{2, static_cast<uint32_t>(p - 1)}};
    model.points3D[p] = point;
  }
  Ok(model.Validate());
  return model;
}

// The harness's input: one format byte (even: binary, odd: text), then the
// three files separated by "\n@@@\n".
void ColmapSeeds() {
  const SparseModel model = SmallModel();
  const fs::path dir = fs::temp_directory_path() / ("viewsphere-fuzz-model-" + std::to_string(::getpid()));
  for (const bool binary : {true, false}) {
    fs::remove_all(dir);
    Ok(WriteSparseModel(model, dir.string(), binary ? ModelFormat::kBinary : ModelFormat::kText));
    const std::string ext = binary ? ".bin" : ".txt";
    std::string input(1, binary ? '\x00' : '\x01');
    input += ReadAll(dir / ("cameras" + ext)) + "\n@@@\n" + ReadAll(dir / ("images" + ext)) + "\n@@@\n" +
             ReadAll(dir / ("points3D" + ext));
    Write("colmap_model", binary ? "binary_model" : "text_model", input);
  }
  fs::remove_all(dir);
}

void PlySeeds() {
  const fs::path dir = fs::temp_directory_path() / ("viewsphere-fuzz-ply-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  open3d::geometry::TriangleMesh mesh;
  mesh.vertices_ = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  mesh.triangles_ = {{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}};
  mesh.vertex_colors_ = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  mesh.ComputeVertexNormals();
  open3d::geometry::PointCloud cloud;
  cloud.points_ = mesh.vertices_;
  cloud.normals_ = mesh.vertex_normals_;
  cloud.colors_ = mesh.vertex_colors_;
  Ok(WriteCloudPly((dir / "cloud.ply").string(), cloud));
  Ok(WriteMeshPly((dir / "mesh.ply").string(), mesh));
  open3d::io::WritePointCloudOption ascii;
  ascii.write_ascii = open3d::io::WritePointCloudOption::IsAscii::Ascii;
  VS_CHECK(open3d::io::WritePointCloud((dir / "ascii.ply").string(), cloud, ascii));
  for (const char* name : {"cloud.ply", "mesh.ply", "ascii.ply"}) Write("ply", name, ReadAll(dir / name));
  fs::remove_all(dir);
}

// A JPEG whose EXIF makes Exiv2 0.27 throw std::out_of_range, not an
// Exiv2::AnyError (issue 13, item 5): a Canon maker note whose AFInfo2 tag
// (0x0026) claims 16384 AF points. Exiv2's decodeCanonAFInfo sums the record
// sizes in a uint16_t, which wraps (8 + 4 * 16384 + 3 * 1024 = 3080 mod
// 65536), so its size check passes for 3080 values and the copy then reads
// past them with std::vector::at. Little-endian TIFF inside APP1:
//   8: IFD0 {Make "Canon", ExifIFD -> 44}   44: ExifIFD {MakerNote -> 62}
//   62: Canon IFD {0x0026 SHORT x 3080 -> 80}   80: the values.
std::vector<uint8_t> CanonAfInfoJpeg() {
  std::string tiff;
  const auto u16 = [&tiff](uint32_t v) {
    tiff += static_cast<char>(v & 0xFF);
    tiff += static_cast<char>((v >> 8) & 0xFF);
  };
  const auto u32 = [&](uint32_t v) {
    u16(v & 0xFFFF);
    u16(v >> 16);
  };
  const auto entry = [&](uint32_t tag, uint32_t type, uint32_t count, uint32_t value) {
    u16(tag);
    u16(type);
    u32(count);
    u32(value);
  };
  constexpr uint32_t kValues = 3080;
  tiff += "II";
  u16(42);
  u32(8);
  u16(2);                                   // IFD0 at 8
  entry(0x010F, 2, 6, 38);                  // Make, ASCII
  entry(0x8769, 4, 1, 44);                  // Exif IFD pointer
  u32(0);
  tiff += std::string("Canon", 6);          // at 38 (with its NUL)
  u16(1);                                   // Exif IFD at 44
  entry(0x927C, 7, 18 + kValues * 2, 62);   // MakerNote, UNDEFINED
  u32(0);
  u16(1);                                   // Canon maker note IFD at 62
  entry(0x0026, 3, kValues, 80);            // AFInfo2, SHORT
  u32(0);
  VS_CHECK(tiff.size() == 80);
  u16(kValues * 2);                         // AFInfoSize: bytes of the tag (Exiv2 checks it)
  u16(1);                                   // AFAreaMode
  u16(16384);                               // AFNumPoints: the wrap
  for (uint32_t i = 3; i < kValues; ++i) u16(0);
  const std::string app1_payload = std::string("Exif\0\0", 6) + tiff;
  const size_t length = app1_payload.size() + 2;
  VS_CHECK(length < 65536);
  std::vector<uint8_t> jpeg = Encode(".jpg", Picture(8, 8), {cv::IMWRITE_JPEG_QUALITY, 30});
  std::vector<uint8_t> segment = {0xFF, 0xE1, static_cast<uint8_t>(length >> 8), static_cast<uint8_t>(length & 0xFF)};
  segment.insert(segment.end(), app1_payload.begin(), app1_payload.end());
  jpeg.insert(jpeg.begin() + 2, segment.begin(), segment.end());  // right after SOI
  return jpeg;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR (fixtures/fuzz)\n", argv[0]);
    return 2;
  }
  out_dir = argv[1];
  ExifSeeds();
  ImageHeaderSeeds();
  SessionSeeds();
  EditSeeds();
  ColmapSeeds();
  PlySeeds();
  // Authored, not found by the fuzzer: kept with the regressions it is one of.
  Write("exif/regressions", "exiv2_canon_afinfo_out_of_range.jpg", CanonAfInfoJpeg());
  return 0;
}
