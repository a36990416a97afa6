#include "capture/intrinsics.h"

#include "capture/durable_file.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include <nlohmann/json.hpp>

namespace viewsphere {

namespace {

// Indexed by COLMAP's model id (COLMAP 3.8, src/base/camera_models.h).
constexpr std::array<CameraModelInfo, 11> kCameraModels = {{
    {0, "SIMPLE_PINHOLE", "f,cx,cy", 3, true, true},
    {1, "PINHOLE", "fx,fy,cx,cy", 4, false, true},
    {2, "SIMPLE_RADIAL", "f,cx,cy,k", 4, true, true},
    {3, "RADIAL", "f,cx,cy,k1,k2", 5, true, true},
    {4, "OPENCV", "fx,fy,cx,cy,k1,k2,p1,p2", 8, false, true},
    {5, "OPENCV_FISHEYE", "fx,fy,cx,cy,k1,k2,k3,k4", 8, false, false},
    {6, "FULL_OPENCV", "fx,fy,cx,cy,k1,k2,p1,p2,k3,k4,k5,k6", 12, false, false},
    {7, "FOV", "fx,fy,cx,cy,omega", 5, false, false},
    {8, "SIMPLE_RADIAL_FISHEYE", "f,cx,cy,k", 4, true, false},
    {9, "RADIAL_FISHEYE", "f,cx,cy,k1,k2", 5, true, false},
    {10, "THIN_PRISM_FISHEYE", "fx,fy,cx,cy,k1,k2,p1,p2,k3,k4,sx1,sy1", 12, false, false},
}};
static_assert([] {
  for (size_t i = 0; i < kCameraModels.size(); ++i)
    if (kCameraModels[i].colmap_id != static_cast<int>(i)) return false;
  return true;
}(), "kCameraModels must be indexed by COLMAP model id");

// A model CameraIntrinsics computes with, or nullptr.
const CameraModelInfo* FindModel(const std::string& name) {
  const CameraModelInfo* m = FindCameraModel(name);
  return m && m->supported ? m : nullptr;
}

std::string KnownModels() {
  std::string out;
  for (const CameraModelInfo& m : kCameraModels)
    if (m.supported) out += (out.empty() ? "" : ", ") + std::string(m.name);
  return out;
}

// Shortest text that reads back as exactly `value`.
std::string ExactDouble(double value) {
  char buffer[64];
  auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  VS_CHECK(ec == std::errc());
  return std::string(buffer, end);
}

std::string Trim(const std::string& s) {
  size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

// Lowercase, runs of whitespace/underscores/hyphens folded to one space.
std::string NormalizeName(const std::string& s) {
  std::string out;
  bool pending_space = false;
  for (char c : s) {
    unsigned char u = static_cast<unsigned char>(c);
    if (std::isspace(u) || c == '_' || c == '-' || c == '\0') {
      pending_space = !out.empty();
      continue;
    }
    if (pending_space) out += ' ';
    pending_space = false;
    out += static_cast<char>(std::tolower(u));
  }
  return out;
}

CameraIntrinsics CenteredPinhole(double focal_px, int width, int height, const char* source) {
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = width;
  k.height = height;
  k.params = {focal_px, focal_px, width / 2.0, height / 2.0};
  k.source = source;
  return k;
}

// Sensor widths (mm) of common cameras and phones; the width is the sensor's
// long side. Brand is matched as a word of EXIF Make ("NIKON CORPORATION"
// has "nikon"), model after normalisation and with a leading brand word
// removed ("Canon PowerShot A10" -> "powershot a10").
struct SensorEntry {
  const char* brand;
  const char* model;
  double width_mm;
};

constexpr SensorEntry kSensorTable[] = {
    // Compact cameras.
    {"canon", "powershot a10", 5.23},  // from its own FocalPlaneXResolution (640 px / 3106.8 dpi)
    {"canon", "powershot a20", 5.27},
    {"canon", "powershot s95", 7.44},
    {"canon", "powershot g12", 7.44},
    {"canon", "powershot g7 x", 13.2},
    {"kodak", "z612 zoom digital camera", 5.76},  // 1/2.5"
    {"sony", "dsc rx100", 13.2},
    {"panasonic", "dmc lx5", 8.07},
    // DSLRs and mirrorless (APS-C, full frame, four thirds).
    {"nikon", "d60", 23.6},
    {"nikon", "d40", 23.7},
    {"nikon", "d90", 23.6},
    {"nikon", "d3100", 23.1},
    {"nikon", "d3200", 23.2},
    {"nikon", "d5100", 23.6},
    {"nikon", "d7000", 23.6},
    {"nikon", "d700", 36.0},
    {"nikon", "d800", 35.9},
    {"canon", "eos 550d", 22.3},
    {"canon", "eos 600d", 22.3},
    {"canon", "eos 7d", 22.3},
    {"canon", "eos 5d mark ii", 36.0},
    {"canon", "eos 5d mark iii", 36.0},
    {"canon", "eos 6d", 35.8},
    {"sony", "ilce 7", 35.8},
    {"sony", "ilce 6000", 23.5},
    {"fujifilm", "x t2", 23.5},
    {"olympus", "e m5", 17.3},
    {"panasonic", "dmc gh4", 17.3},
    // Phones (main camera).
    {"lg", "lm v510n", 5.64},  // LG V50: 12 MP 1/2.55", 4032 px x 1.4 um
    {"apple", "iphone 4s", 4.54},
    {"apple", "iphone 5", 4.54},
    {"apple", "iphone 6", 4.8},
    {"samsung", "sm g930f", 5.64},  // Galaxy S7: 4032 px x 1.4 um
    {"google", "pixel", 6.17},
    {"gopro", "hero4 black", 6.17},
};

bool MakeHasBrand(const std::string& make, const std::string& brand) {
  // "lge" is LG Electronics: accept a brand that prefixes a make word.
  std::istringstream words(make);
  std::string word;
  while (words >> word)
    if (word.compare(0, brand.size(), brand) == 0) return true;
  return false;
}

// WriteExifToBuffer stores a value as an unsigned rational with the largest
// power-of-ten denominator (up to 1e6) that fits 32 bits, and ReadExif reads
// rationals as signed: a numerator of 2^31 or more comes back negative.
bool FitsSignedRational(double value) {
  double den = 1e6;
  while (den > 1 && value * den > 4294967295.0) den /= 10;
  return std::llround(value * den) <= 2147483647LL;
}

}  // namespace

double CameraIntrinsics::fx() const {
  VS_CHECK_MSG(!params.empty(), "intrinsics without parameters");
  return params[0];
}

double CameraIntrinsics::fy() const {
  const CameraModelInfo* m = FindModel(model);
  VS_CHECK_MSG(m && static_cast<int>(params.size()) == m->num_params, "intrinsics fail Check(): " + model);
  return m->single_focal ? params[0] : params[1];
}

double CameraIntrinsics::cx() const {
  const CameraModelInfo* m = FindModel(model);
  VS_CHECK_MSG(m && static_cast<int>(params.size()) == m->num_params, "intrinsics fail Check(): " + model);
  return m->single_focal ? params[1] : params[2];
}

double CameraIntrinsics::cy() const {
  const CameraModelInfo* m = FindModel(model);
  VS_CHECK_MSG(m && static_cast<int>(params.size()) == m->num_params, "intrinsics fail Check(): " + model);
  return m->single_focal ? params[2] : params[3];
}

cv::Matx33d CameraIntrinsics::K() const {
  return cv::Matx33d(fx(), 0.0, cx(), 0.0, fy(), cy(), 0.0, 0.0, 1.0);
}

cv::Matx33d CameraIntrinsics::OpenCvK() const {
  return cv::Matx33d(fx(), 0.0, cx() - 0.5, 0.0, fy(), cy() - 0.5, 0.0, 0.0, 1.0);
}

std::vector<double> CameraIntrinsics::DistortionCoeffs() const {
  const CameraModelInfo* m = FindModel(model);
  VS_CHECK_MSG(m && static_cast<int>(params.size()) == m->num_params, "intrinsics fail Check(): " + model);
  if (model == "SIMPLE_RADIAL") return {params[3], 0.0, 0.0, 0.0};
  if (model == "RADIAL") return {params[3], params[4], 0.0, 0.0};
  if (model == "OPENCV") return {params[4], params[5], params[6], params[7]};
  return {0.0, 0.0, 0.0, 0.0};
}

std::string CameraIntrinsics::ParamsString() const {
  std::string out;
  for (size_t i = 0; i < params.size(); ++i) out += (i ? "," : "") + ExactDouble(params[i]);
  return out;
}

CameraIntrinsics CameraIntrinsics::Scaled(int new_width, int new_height) const {
  VS_CHECK(Check().ok());
  VS_CHECK(new_width > 0 && new_height > 0);
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  CameraIntrinsics out = *this;
  out.width = new_width;
  out.height = new_height;
  const CameraModelInfo* m = FindModel(model);
  // Principal points scale exactly: COLMAP's pixel grid starts at the
  // image corner. Distortion acts on normalised coordinates and is unchanged.
  if (m->single_focal && std::abs(sx - sy) > 1e-12 * std::max(sx, sy)) {
    // One focal cannot hold two scales: promote to the two-focal model.
    const std::vector<double> d = DistortionCoeffs();
    const bool distorted = model != "SIMPLE_PINHOLE";
    out.model = distorted ? "OPENCV" : "PINHOLE";
    out.params = {fx() * sx, fy() * sy, cx() * sx, cy() * sy};
    if (distorted) out.params.insert(out.params.end(), d.begin(), d.end());
    return out;
  }
  if (m->single_focal) {
    out.params[0] *= sx;
    out.params[1] *= sx;
    out.params[2] *= sy;
  } else {
    out.params[0] *= sx;
    out.params[1] *= sy;
    out.params[2] *= sx;
    out.params[3] *= sy;
  }
  return out;
}

Status CameraIntrinsics::Check() const {
  const CameraModelInfo* m = FindModel(model);
  if (!m)
    return Status(StatusCode::kInvalidArgument,
                  "unknown camera model '" + model + "'; use one of " + KnownModels());
  if (static_cast<int>(params.size()) != m->num_params)
    return Status(StatusCode::kInvalidArgument,
                  model + " needs " + std::to_string(m->num_params) + " values " + m->param_names + ", got " +
                      std::to_string(params.size()));
  for (double p : params)
    if (!std::isfinite(p))
      return Status(StatusCode::kInvalidArgument, model + " parameters must be finite numbers: " + ParamsString());
  if (width <= 0 || height <= 0)
    return Status(StatusCode::kInvalidArgument, "camera image size must be positive, got " +
                                                    std::to_string(width) + "x" + std::to_string(height));
  if (fx() <= 0 || fy() <= 0)
    return Status(StatusCode::kInvalidArgument, "focal length must be positive: " + model + " " + ParamsString());
  if (cx() < 0 || cx() > width || cy() < 0 || cy() > height)
    return Status(StatusCode::kInvalidArgument,
                  "principal point (" + ExactDouble(cx()) + ", " + ExactDouble(cy()) + ") lies outside the " +
                      std::to_string(width) + "x" + std::to_string(height) + " image");
  return Status::Ok();
}

std::span<const CameraModelInfo> CameraModels() { return kCameraModels; }

const CameraModelInfo* FindCameraModel(std::string_view name) {
  for (const CameraModelInfo& m : kCameraModels)
    if (name == m.name) return &m;
  return nullptr;
}

const CameraModelInfo* FindCameraModelById(int colmap_id) {
  if (colmap_id < 0 || colmap_id >= static_cast<int>(kCameraModels.size())) return nullptr;
  return &kCameraModels[static_cast<size_t>(colmap_id)];
}

int CameraModelNumParams(const std::string& model) {
  const CameraModelInfo* m = FindModel(model);
  return m ? m->num_params : 0;
}

StatusOr<CameraIntrinsics> ParseCameraParams(const std::string& spec, int width, int height) {
  const std::string prefix = "--camera-params: ";
  const std::string text = Trim(spec);
  const size_t space = text.find_first_of(" \t");
  if (space == std::string::npos)
    return Status(StatusCode::kInvalidArgument,
                  prefix + "expected \"MODEL v1,v2,...\" (e.g. \"PINHOLE 520,520,320,240\"), got '" + spec + "'");
  CameraIntrinsics k;
  k.model = text.substr(0, space);
  for (char& c : k.model) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  const CameraModelInfo* m = FindModel(k.model);
  if (!m)
    return Status(StatusCode::kInvalidArgument,
                  prefix + "unknown camera model '" + text.substr(0, space) + "'; use one of " + KnownModels());
  std::string values = Trim(text.substr(space));
  size_t start = 0;
  while (start <= values.size()) {
    size_t comma = values.find(',', start);
    const std::string item = Trim(values.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    double v = 0.0;
    auto [end, ec] = std::from_chars(item.data(), item.data() + item.size(), v);
    if (item.empty() || ec != std::errc() || end != item.data() + item.size() || !std::isfinite(v))
      return Status(StatusCode::kInvalidArgument,
                    prefix + "value " + std::to_string(k.params.size() + 1) + " of " + k.model + " is '" + item +
                        "', not a number (expected " + m->param_names + ")");
    k.params.push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (static_cast<int>(k.params.size()) != m->num_params)
    return Status(StatusCode::kInvalidArgument, prefix + k.model + " needs " + std::to_string(m->num_params) +
                                                    " values " + m->param_names + ", got " +
                                                    std::to_string(k.params.size()));
  k.width = width;
  k.height = height;
  k.source = "user";
  if (width <= 0 || height <= 0) {
    // Size not known yet: check what can be checked without it.
    if (k.fx() <= 0 || k.fy() <= 0)
      return Status(StatusCode::kInvalidArgument, prefix + "focal length must be positive: " + spec);
    return k;
  }
  Status check = k.Check();
  if (!check.ok()) return Status(StatusCode::kInvalidArgument, prefix + check.message());
  return k;
}

std::optional<double> SensorWidthMm(const std::string& make, const std::string& model) {
  const std::string make_n = NormalizeName(make);
  const std::string model_n = NormalizeName(model);
  if (make_n.empty() || model_n.empty()) return std::nullopt;
  // The model with a leading brand or make word removed ("NIKON D60" -> "d60").
  std::string model_tail;
  const size_t space = model_n.find(' ');
  if (space != std::string::npos) {
    const std::string first = model_n.substr(0, space);
    if (MakeHasBrand(make_n, first)) model_tail = model_n.substr(space + 1);
  }
  for (const SensorEntry& e : kSensorTable) {
    if (!MakeHasBrand(make_n, e.brand)) continue;
    if (model_n == e.model || model_tail == e.model) return e.width_mm;
  }
  return std::nullopt;
}

std::optional<CameraIntrinsics> IntrinsicsFromExif(const ExifInfo& exif, int width, int height) {
  if (width <= 0 || height <= 0) return std::nullopt;
  // COLMAP 3.8's convention (Bitmap::ExifFocalLength): the focal in pixels is
  // relative to the image's long side, so this prior is the one COLMAP
  // derives from the same file.
  const double max_size = std::max(width, height);
  const bool has_focal = exif.focal_length_mm && *exif.focal_length_mm > 0;

  // 1. Focal length and the sensor's pixel pitch from the focal-plane resolution.
  if (has_focal && exif.focal_plane_x_resolution && *exif.focal_plane_x_resolution > 0) {
    if (std::optional<double> unit_mm = exif.FocalPlaneUnitMm()) {
      // PixelXDimension is the width the resolution refers to (the width at
      // capture); an image resized later keeps it, so scale to the real width.
      const double pixel_x_dim =
          exif.pixel_x_dimension && *exif.pixel_x_dimension > 0 ? *exif.pixel_x_dimension : width;
      const double sensor_width_mm = pixel_x_dim * *unit_mm / *exif.focal_plane_x_resolution;
      return CenteredPinhole(*exif.focal_length_mm / sensor_width_mm * max_size, width, height, "exif");
    }
  }
  // 2. The 35 mm equivalent. Like COLMAP, the long side is taken as 35 mm
  // (not the 36 mm film width): on the sample data sets this lands 2.3-2.5 %
  // from the reference focal, against 5 % with 36 mm.
  if (exif.focal_length_35mm && *exif.focal_length_35mm > 0)
    return CenteredPinhole(*exif.focal_length_35mm / 35.0 * max_size, width, height, "exif-35mm");
  // 3. Focal length and a sensor width from the built-in table.
  if (has_focal && exif.make && exif.model) {
    if (std::optional<double> sensor_mm = SensorWidthMm(*exif.make, *exif.model))
      return CenteredPinhole(*exif.focal_length_mm / *sensor_mm * max_size, width, height, "sensor-table");
  }
  return std::nullopt;
}

CameraIntrinsics IntrinsicsFromPixelPitch(double focal_length_mm, double pixel_pitch_um, int width, int height) {
  VS_CHECK(focal_length_mm > 0 && pixel_pitch_um > 0 && width > 0 && height > 0);
  return CenteredPinhole(focal_length_mm * 1000.0 / pixel_pitch_um, width, height, "genicam");
}

ExifInfo ExifForIntrinsics(const CameraIntrinsics& intrinsics, double pixel_pitch_um) {
  VS_CHECK(intrinsics.Check().ok());
  VS_CHECK(pixel_pitch_um > 0);
  const int width = intrinsics.width;
  const int height = intrinsics.height;
  const double max_size = std::max(width, height);
  ExifInfo exif;
  exif.make = "viewsphere";  // not in COLMAP's camera database, so COLMAP reads the focal plane
  // COLMAP gives images the same camera when Make, Model, the focal in mm and
  // the size agree: the parameters in Model keep different intrinsics apart.
  exif.model = intrinsics.model + " " + intrinsics.ParamsString();
  // COLMAP reads FocalLength as printed by FreeImage, rounded to 0.1 mm: use
  // a focal that prints exactly and put the remainder into the resolution.
  const double nominal_mm = intrinsics.fx() * pixel_pitch_um / 1000.0;
  const double focal_mm = std::max(1.0, std::round(nominal_mm * 10.0)) / 10.0;
  exif.focal_length_mm = focal_mm;
  // COLMAP 3.8 knows only inch (2) and cm (3) as focal-plane units (mm and um
  // fall back to its default focal). Its focal: f_mm / (PixelXDimension * cm /
  // resolution) * max(width, height).
  exif.pixel_x_dimension = width;
  exif.pixel_y_dimension = height;
  const double x_res_per_cm = intrinsics.fx() * width * 10.0 / (focal_mm * max_size);
  const double y_res_per_cm = x_res_per_cm * intrinsics.fy() / intrinsics.fx();
  // cm unless a resolution's rational would not read back (see
  // FitsSignedRational); then inch, whose values are 2.54x and so fit.
  const bool use_cm = FitsSignedRational(x_res_per_cm) && FitsSignedRational(y_res_per_cm);
  const double per_unit = use_cm ? 1.0 : 2.54;
  exif.focal_plane_resolution_unit = use_cm ? 3 : 2;
  exif.focal_plane_x_resolution = x_res_per_cm * per_unit;
  exif.focal_plane_y_resolution = y_res_per_cm * per_unit;
  return exif;
}

namespace {

Status CorruptCalibration(const std::string& path, const std::string& what) {
  return Status(StatusCode::kCorrupt, "calibration file " + path + ": " + what +
                                          "; recreate it with `viewsphere calibrate`");
}

}  // namespace

Status SaveCalibration(const std::string& path, const Calibration& calibration) {
  Status check = calibration.intrinsics.Check();
  if (!check.ok()) return Status(StatusCode::kInvalidArgument, "not saving calibration to " + path + ": " + check.message());
  nlohmann::json j;
  j["format"] = "viewsphere-calibration";
  j["version"] = 1;
  j["camera_uri"] = calibration.camera_uri;
  j["board"] = calibration.board;
  j["model"] = calibration.intrinsics.model;
  j["width"] = calibration.intrinsics.width;
  j["height"] = calibration.intrinsics.height;
  j["params"] = calibration.intrinsics.params;
  j["source"] = calibration.intrinsics.source;
  j["rms_reprojection_px"] = calibration.rms_reprojection_px;
  j["num_views"] = calibration.num_views;
  // Written beside the target and renamed, so an old file survives a failed write.
  return WriteFileDurably(path, [&j, &path](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      return Status(StatusCode::kIoError,
                    "cannot write calibration file " + path + ": check the folder exists and is writable");
    out << j.dump(2) << "\n";
    if (!out.flush()) return Status(StatusCode::kIoError, "failed writing calibration file " + path + " (disk full?)");
    return Status::Ok();
  });
}

StatusOr<Calibration> LoadCalibration(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    return Status(StatusCode::kNotFound,
                  "calibration file " + path + " does not exist; create it with `viewsphere calibrate`");
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kIoError, "cannot read calibration file " + path + ": check its permissions");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    return CorruptCalibration(path, std::string("not valid JSON (") + e.what() + ")");
  }
  if (!j.is_object() || j.value("format", "") != "viewsphere-calibration")
    return CorruptCalibration(path, "not a viewsphere calibration (no \"format\": \"viewsphere-calibration\")");
  Calibration c;
  try {
    for (const char* key : {"model", "width", "height", "params"})
      if (!j.contains(key)) return CorruptCalibration(path, std::string("missing \"") + key + "\"");
    c.intrinsics.model = j.at("model").get<std::string>();
    c.intrinsics.width = j.at("width").get<int>();
    c.intrinsics.height = j.at("height").get<int>();
    c.intrinsics.params = j.at("params").get<std::vector<double>>();
    c.intrinsics.source = j.value("source", std::string("calibration"));
    c.rms_reprojection_px = j.value("rms_reprojection_px", 0.0);
    c.num_views = j.value("num_views", 0);
    c.camera_uri = j.value("camera_uri", std::string());
    c.board = j.value("board", std::string());
  } catch (const nlohmann::json::exception& e) {
    return CorruptCalibration(path, std::string("a field has the wrong type (") + e.what() + ")");
  }
  Status check = c.intrinsics.Check();
  if (!check.ok()) return CorruptCalibration(path, check.message());
  return c;
}

}  // namespace viewsphere
