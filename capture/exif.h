// The EXIF fields viewsphere reads from and writes into shots (exiv2).
// Written so that COLMAP derives an exact focal prior: FocalLength +
// FocalPlaneXResolution + FocalPlaneResolutionUnit + PixelXDimension, and no
// FocalLengthIn35mmFilm (an integer tag COLMAP prefers, which rounds).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "capture/status.h"

namespace viewsphere {

struct ExifInfo {
  std::optional<std::string> make;                 // Exif.Image.Make
  std::optional<std::string> model;                // Exif.Image.Model
  std::optional<double> focal_length_mm;           // Exif.Photo.FocalLength
  std::optional<double> focal_length_35mm;         // Exif.Photo.FocalLengthIn35mmFilm
  std::optional<double> focal_plane_x_resolution;  // pixels per unit, Exif.Photo.FocalPlaneXResolution
  std::optional<double> focal_plane_y_resolution;  // pixels per unit, Exif.Photo.FocalPlaneYResolution
  std::optional<int> focal_plane_resolution_unit;  // 2 = inch, 3 = cm, 4 = mm (EXIF), 5 = um
  std::optional<double> subject_distance_m;        // Exif.Photo.SubjectDistance
  std::optional<std::string> datetime_original;    // "YYYY:MM:DD HH:MM:SS"
  std::optional<int> pixel_x_dimension;            // Exif.Photo.PixelXDimension
  std::optional<int> pixel_y_dimension;            // Exif.Photo.PixelYDimension
  std::optional<double> exposure_time_s;           // Exif.Photo.ExposureTime
  std::optional<double> iso;                       // Exif.Photo.ISOSpeedRatings

  bool empty() const;
  // Millimetres per focal-plane unit (25.4 for inch), or nullopt when unknown.
  std::optional<double> FocalPlaneUnitMm() const;
};

// Reads the EXIF of an image file. A file without EXIF gives an empty
// ExifInfo; a file exiv2 cannot parse gives kCorrupt naming the file.
StatusOr<ExifInfo> ReadExif(const std::string& path);
// Same, from an encoded image in memory.
StatusOr<ExifInfo> ReadExifFromBuffer(const std::vector<uint8_t>& encoded, const std::string& name);

// Writes the set fields of `exif` into the encoded JPEG in memory (in place),
// leaving FocalLengthIn35mmFilm out unless set. `name` is used in messages.
Status WriteExifToBuffer(const ExifInfo& exif, std::vector<uint8_t>* encoded_jpeg, const std::string& name);

}  // namespace viewsphere
