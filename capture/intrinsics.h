// Camera intrinsics in COLMAP's camera models, and where they come from:
// a calibration file, the user (--camera-params "PINHOLE fx,fy,cx,cy"),
// GenICam pixel pitch, or EXIF (FocalLength + focal-plane resolution; else
// 35 mm equivalent; else a sensor-width table for common Make/Model).
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/exif.h"
#include "capture/status.h"

namespace viewsphere {

struct CameraIntrinsics {
  // COLMAP model name: SIMPLE_PINHOLE (f,cx,cy), PINHOLE (fx,fy,cx,cy),
  // SIMPLE_RADIAL (f,cx,cy,k), RADIAL (f,cx,cy,k1,k2),
  // OPENCV (fx,fy,cx,cy,k1,k2,p1,p2).
  std::string model = "PINHOLE";
  int width = 0;               // image width the parameters refer to, pixels
  int height = 0;              // image height, pixels
  std::vector<double> params;  // in COLMAP's order for `model`
  // Where they came from: "calibration", "user", "genicam", "exif",
  // "exif-35mm", "sensor-table", "synthetic".
  std::string source;

  double fx() const;
  double fy() const;
  double cx() const;
  double cy() const;
  // The parameters as a matrix, in COLMAP's pixel convention (the centre of
  // the top-left pixel is (0.5, 0.5)).
  cv::Matx33d K() const;
  // K in OpenCV's convention (centre of the top-left pixel is (0, 0)): the
  // principal point is 0.5 px smaller. Use it with cv:: functions.
  cv::Matx33d OpenCvK() const;
  // OpenCV distortion coefficients (k1,k2,p1,p2) implied by the model.
  std::vector<double> DistortionCoeffs() const;
  // "fx,fy,cx,cy" with full precision, for colmap's --ImageReader.camera_params.
  std::string ParamsString() const;
  // The same camera for an image resized to width x height.
  CameraIntrinsics Scaled(int new_width, int new_height) const;
  Status Check() const;
};

// One of COLMAP's camera models (COLMAP 3.8, src/base/camera_models.h). The
// single table of them: recon's Colmap* helpers read it too.
struct CameraModelInfo {
  int colmap_id;            // COLMAP's model id (cameras table, cameras.bin/txt)
  const char* name;         // "SIMPLE_RADIAL"
  const char* param_names;  // in COLMAP's order, for messages: "f,cx,cy,k"
  int num_params;
  bool single_focal;        // f instead of fx,fy
  bool supported;           // CameraIntrinsics computes with it (the five models above)
};
// Every COLMAP 3.8 model, indexed by id (CameraModels()[i].colmap_id == i):
// SIMPLE_PINHOLE 0, PINHOLE 1, SIMPLE_RADIAL 2, RADIAL 3, OPENCV 4,
// OPENCV_FISHEYE 5, FULL_OPENCV 6, FOV 7, SIMPLE_RADIAL_FISHEYE 8,
// RADIAL_FISHEYE 9, THIN_PRISM_FISHEYE 10.
std::span<const CameraModelInfo> CameraModels();
// The model of that name / COLMAP id, supported or not; nullptr when COLMAP has none.
const CameraModelInfo* FindCameraModel(std::string_view name);
const CameraModelInfo* FindCameraModelById(int colmap_id);

// Number of parameters of a model CameraIntrinsics supports, or 0 for any
// other name (also for COLMAP models it does not support, e.g. FULL_OPENCV).
int CameraModelNumParams(const std::string& model);

// Parses "PINHOLE fx,fy,cx,cy" (any model above). kInvalidArgument names the
// problem (unknown model, wrong count, non-numeric value).
StatusOr<CameraIntrinsics> ParseCameraParams(const std::string& spec, int width, int height);

// Best intrinsics EXIF allows for an image of width x height, or nullopt.
std::optional<CameraIntrinsics> IntrinsicsFromExif(const ExifInfo& exif, int width, int height);
// Sensor width in mm for a known Make/Model (a small built-in table).
std::optional<double> SensorWidthMm(const std::string& make, const std::string& model);
// From a GenICam pixel pitch (micrometres) and a lens focal length (mm).
CameraIntrinsics IntrinsicsFromPixelPitch(double focal_length_mm, double pixel_pitch_um, int width, int height);

// EXIF fields that make COLMAP read exactly `intrinsics.fx()` as its focal
// prior (FocalLength + FocalPlaneX/YResolution + unit + PixelX/YDimension, no
// 35 mm tag). `pixel_pitch_um` sets the nominal sensor (real pitch if known);
// FocalLength is rounded to 0.1 mm (COLMAP reads it so) and the resolution
// absorbs the rest. Make is "viewsphere" (not in COLMAP's camera database) and
// Model carries the parameters, so COLMAP gives different intrinsics different
// cameras (it shares a camera between images with equal Make, Model, focal mm
// and size).
ExifInfo ExifForIntrinsics(const CameraIntrinsics& intrinsics, double pixel_pitch_um = 2.0);

// A calibration file written by `viewsphere calibrate` and read by sessions (JSON).
struct Calibration {
  CameraIntrinsics intrinsics;  // model OPENCV or PINHOLE
  double rms_reprojection_px = 0.0;  // RMS reprojection error of the fit
  int num_views = 0;                 // board views used
  std::string camera_uri;            // camera it was made for
  std::string board;                 // board spec, e.g. "chessboard:9x6:25"
};
Status SaveCalibration(const std::string& path, const Calibration& calibration);
StatusOr<Calibration> LoadCalibration(const std::string& path);

}  // namespace viewsphere
