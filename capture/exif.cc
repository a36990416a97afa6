#include "capture/exif.h"

#include <cmath>
#include <exiv2/exiv2.hpp>

namespace viewsphere {

bool ExifInfo::empty() const {
  return !make && !model && !focal_length_mm && !focal_length_35mm && !focal_plane_x_resolution &&
         !focal_plane_y_resolution && !focal_plane_resolution_unit && !subject_distance_m &&
         !datetime_original && !pixel_x_dimension && !pixel_y_dimension && !exposure_time_s && !iso;
}

std::optional<double> ExifInfo::FocalPlaneUnitMm() const {
  if (!focal_plane_resolution_unit) return std::nullopt;
  switch (*focal_plane_resolution_unit) {
    case 2: return 25.4;
    case 3: return 10.0;
    case 4: return 1.0;
    case 5: return 0.001;
    default: return std::nullopt;
  }
}

namespace {

// Exiv2 logs warnings to stderr by default; viewsphere reports its own errors.
void QuietExiv2() {
  static bool once = [] {
    Exiv2::LogMsg::setLevel(Exiv2::LogMsg::mute);
    return true;
  }();
  (void)once;
}

std::optional<double> FloatTag(const Exiv2::ExifData& data, const char* key) {
  auto it = data.findKey(Exiv2::ExifKey(key));
  if (it == data.end() || it->count() == 0) return std::nullopt;
  // Rationals are read exactly: toFloat() is single precision.
  const Exiv2::TypeId type = it->typeId();
  double v;
  if (type == Exiv2::unsignedRational) {
    // toRational() is signed: numerators >= 2^31 would come back negative.
    const auto* value = dynamic_cast<const Exiv2::URationalValue*>(&it->value());
    if (value == nullptr || value->value_.empty() || value->value_[0].second == 0) return std::nullopt;
    v = static_cast<double>(value->value_[0].first) / static_cast<double>(value->value_[0].second);
  } else if (type == Exiv2::signedRational) {
    Exiv2::Rational r = it->toRational(0);
    if (r.second == 0) return std::nullopt;
    v = static_cast<double>(r.first) / static_cast<double>(r.second);
  } else {
    v = static_cast<double>(it->toFloat(0));
  }
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<std::string> StringTag(const Exiv2::ExifData& data, const char* key) {
  auto it = data.findKey(Exiv2::ExifKey(key));
  if (it == data.end() || it->count() == 0) return std::nullopt;
  std::string s = it->toString();
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  if (s.empty()) return std::nullopt;
  return s;
}

ExifInfo FromExifData(const Exiv2::ExifData& data) {
  ExifInfo info;
  info.make = StringTag(data, "Exif.Image.Make");
  info.model = StringTag(data, "Exif.Image.Model");
  info.focal_length_mm = FloatTag(data, "Exif.Photo.FocalLength");
  info.focal_length_35mm = FloatTag(data, "Exif.Photo.FocalLengthIn35mmFilm");
  info.focal_plane_x_resolution = FloatTag(data, "Exif.Photo.FocalPlaneXResolution");
  info.focal_plane_y_resolution = FloatTag(data, "Exif.Photo.FocalPlaneYResolution");
  // Integers come from untrusted files: out of range is absent, never a cast of a huge double.
  const auto int_tag = [&data](const char* key, double lo, double hi) -> std::optional<int> {
    std::optional<double> v = FloatTag(data, key);
    if (!v || *v < lo || *v > hi) return std::nullopt;
    return static_cast<int>(*v);
  };
  info.focal_plane_resolution_unit = int_tag("Exif.Photo.FocalPlaneResolutionUnit", 1, 5);
  info.subject_distance_m = FloatTag(data, "Exif.Photo.SubjectDistance");
  info.datetime_original = StringTag(data, "Exif.Photo.DateTimeOriginal");
  info.pixel_x_dimension = int_tag("Exif.Photo.PixelXDimension", 1, 1e6);
  info.pixel_y_dimension = int_tag("Exif.Photo.PixelYDimension", 1, 1e6);
  info.exposure_time_s = FloatTag(data, "Exif.Photo.ExposureTime");
  info.iso = FloatTag(data, "Exif.Photo.ISOSpeedRatings");
  if (info.focal_length_35mm && *info.focal_length_35mm <= 0) info.focal_length_35mm.reset();
  if (info.focal_length_mm && *info.focal_length_mm <= 0) info.focal_length_mm.reset();
  return info;
}

// Rational with enough precision for a focal length or a resolution.
Exiv2::URational ToRational(double value) {
  // The largest power-of-ten denominator (up to 1e6) whose numerator stays
  // below 2^31, so readers that take rationals as signed agree too.
  uint32_t den = 1000000u;
  while (den > 1u && value * den > 2147483647.0) den /= 10u;
  return {static_cast<uint32_t>(std::llround(value * den)), den};
}

StatusOr<ExifInfo> ReadFromImage(Exiv2::Image::AutoPtr image, const std::string& name) {
  try {
    image->readMetadata();
    return FromExifData(image->exifData());
  } catch (const std::exception& e) {  // Exiv2::AnyError, and the std:: errors Exiv2 also throws
    return Status(StatusCode::kCorrupt, "cannot read EXIF of " + name + ": " + e.what());
  }
}

}  // namespace

StatusOr<ExifInfo> ReadExif(const std::string& path) {
  QuietExiv2();
  try {
    return ReadFromImage(Exiv2::ImageFactory::open(path), path);
  } catch (const std::exception& e) {  // Exiv2::AnyError, and the std:: errors Exiv2 also throws
    return Status(StatusCode::kCorrupt, "cannot read EXIF of " + path + ": " + e.what() +
                                            " (is it an image file?)");
  }
}

StatusOr<ExifInfo> ReadExifFromBuffer(const std::vector<uint8_t>& encoded, const std::string& name) {
  QuietExiv2();
  try {
    return ReadFromImage(Exiv2::ImageFactory::open(encoded.data(), static_cast<long>(encoded.size())), name);
  } catch (const std::exception& e) {  // Exiv2::AnyError, and the std:: errors Exiv2 also throws
    return Status(StatusCode::kCorrupt, "cannot read EXIF of " + name + ": " + e.what());
  }
}

Status WriteExifToBuffer(const ExifInfo& exif, std::vector<uint8_t>* encoded, const std::string& name) {
  QuietExiv2();
  try {
    Exiv2::Image::AutoPtr image =
        Exiv2::ImageFactory::open(encoded->data(), static_cast<long>(encoded->size()));
    image->readMetadata();
    Exiv2::ExifData& data = image->exifData();
    if (exif.make) data["Exif.Image.Make"] = *exif.make;
    if (exif.model) data["Exif.Image.Model"] = *exif.model;
    if (exif.focal_length_mm) data["Exif.Photo.FocalLength"] = ToRational(*exif.focal_length_mm);
    if (exif.focal_length_35mm)
      data["Exif.Photo.FocalLengthIn35mmFilm"] = static_cast<uint16_t>(std::lround(*exif.focal_length_35mm));
    if (exif.focal_plane_x_resolution)
      data["Exif.Photo.FocalPlaneXResolution"] = ToRational(*exif.focal_plane_x_resolution);
    if (exif.focal_plane_y_resolution)
      data["Exif.Photo.FocalPlaneYResolution"] = ToRational(*exif.focal_plane_y_resolution);
    if (exif.focal_plane_resolution_unit)
      data["Exif.Photo.FocalPlaneResolutionUnit"] = static_cast<uint16_t>(*exif.focal_plane_resolution_unit);
    if (exif.subject_distance_m) data["Exif.Photo.SubjectDistance"] = ToRational(*exif.subject_distance_m);
    if (exif.datetime_original) data["Exif.Photo.DateTimeOriginal"] = *exif.datetime_original;
    if (exif.pixel_x_dimension)
      data["Exif.Photo.PixelXDimension"] = static_cast<uint32_t>(*exif.pixel_x_dimension);
    if (exif.pixel_y_dimension)
      data["Exif.Photo.PixelYDimension"] = static_cast<uint32_t>(*exif.pixel_y_dimension);
    if (exif.exposure_time_s) {
      double t = *exif.exposure_time_s;
      data["Exif.Photo.ExposureTime"] =
          t < 1.0 ? Exiv2::URational(1, static_cast<uint32_t>(std::lround(1.0 / t))) : ToRational(t);
    }
    if (exif.iso) data["Exif.Photo.ISOSpeedRatings"] = static_cast<uint16_t>(std::lround(*exif.iso));
    image->writeMetadata();
    Exiv2::BasicIo& io = image->io();
    io.seek(0, Exiv2::BasicIo::beg);
    std::vector<uint8_t> out(static_cast<size_t>(io.size()));
    if (io.read(out.data(), static_cast<long>(out.size())) != static_cast<long>(out.size()))
      return Status(StatusCode::kInternal, "short read of EXIF-tagged JPEG for " + name);
    *encoded = std::move(out);
    return Status::Ok();
  } catch (const std::exception& e) {  // Exiv2::AnyError, and the std:: errors Exiv2 also throws
    return Status(StatusCode::kCorrupt, "cannot write EXIF into " + name + ": " + e.what());
  }
}

}  // namespace viewsphere
