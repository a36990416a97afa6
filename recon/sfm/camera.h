// Projection through the COLMAP camera models the SfM engine supports
// (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV), templated so that
// Ceres can differentiate it. Pixels are in COLMAP's convention (the centre of
// the top-left pixel is (0.5, 0.5)); "normalized" coordinates are x/z, y/z of
// the undistorted ray in the camera frame.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "capture/intrinsics.h"
#include "capture/status.h"

namespace viewsphere {

enum class SfmCameraModel { kSimplePinhole, kPinhole, kSimpleRadial, kRadial, kOpenCv };

// The model for a COLMAP model name, or nullopt for models the engine does not support.
std::optional<SfmCameraModel> SfmCameraModelFromName(const std::string& name);
// kUnsupported naming the model when `intrinsics` uses one the engine cannot project.
Status CheckSfmCamera(const CameraIntrinsics& intrinsics);
// Mean focal length in pixels (for converting pixel thresholds to normalized ones).
double SfmMeanFocal(const CameraIntrinsics& intrinsics);

// Normalized (undistorted) coordinates -> pixel, with `params` in COLMAP's order.
template <typename T>
void SfmNormalizedToPixel(SfmCameraModel model, const T* params, const T& x, const T& y, T* u, T* v) {
  T fx, fy, cx, cy;
  T xd = x;
  T yd = y;
  switch (model) {
    case SfmCameraModel::kSimplePinhole:
      fx = params[0], fy = params[0], cx = params[1], cy = params[2];
      break;
    case SfmCameraModel::kPinhole:
      fx = params[0], fy = params[1], cx = params[2], cy = params[3];
      break;
    case SfmCameraModel::kSimpleRadial: {
      fx = params[0], fy = params[0], cx = params[1], cy = params[2];
      const T radial = params[3] * (x * x + y * y);
      xd = x + x * radial;
      yd = y + y * radial;
      break;
    }
    case SfmCameraModel::kRadial: {
      fx = params[0], fy = params[0], cx = params[1], cy = params[2];
      const T r2 = x * x + y * y;
      const T radial = params[3] * r2 + params[4] * r2 * r2;
      xd = x + x * radial;
      yd = y + y * radial;
      break;
    }
    case SfmCameraModel::kOpenCv:
    default: {
      fx = params[0], fy = params[1], cx = params[2], cy = params[3];
      const T k1 = params[4], k2 = params[5], p1 = params[6], p2 = params[7];
      const T x2 = x * x, y2 = y * y, xy = x * y, r2 = x2 + y2;
      const T radial = k1 * r2 + k2 * r2 * r2;
      xd = x + x * radial + T(2) * p1 * xy + p2 * (r2 + T(2) * x2);
      yd = y + y * radial + T(2) * p2 * xy + p1 * (r2 + T(2) * y2);
      break;
    }
  }
  *u = fx * xd + cx;
  *v = fy * yd + cy;
}

// Pixel -> normalized coordinates (distortion removed by fixed-point iteration).
Eigen::Vector2d SfmPixelToNormalized(SfmCameraModel model, const std::vector<double>& params,
                                     const Eigen::Vector2d& pixel);
// Normalized -> pixel for doubles.
Eigen::Vector2d SfmProject(SfmCameraModel model, const std::vector<double>& params, const Eigen::Vector2d& normalized);

}  // namespace viewsphere
