#include "recon/sfm/camera.h"

#include <cmath>

namespace viewsphere {

std::optional<SfmCameraModel> SfmCameraModelFromName(const std::string& name) {
  if (name == "SIMPLE_PINHOLE") return SfmCameraModel::kSimplePinhole;
  if (name == "PINHOLE") return SfmCameraModel::kPinhole;
  if (name == "SIMPLE_RADIAL") return SfmCameraModel::kSimpleRadial;
  if (name == "RADIAL") return SfmCameraModel::kRadial;
  if (name == "OPENCV") return SfmCameraModel::kOpenCv;
  return std::nullopt;
}

Status CheckSfmCamera(const CameraIntrinsics& intrinsics) {
  VS_RETURN_IF_ERROR(intrinsics.Check());
  if (!SfmCameraModelFromName(intrinsics.model))
    return Status(StatusCode::kUnsupported,
                  "camera model " + intrinsics.model +
                      " is not supported by the SfM engine; use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or "
                      "OPENCV intrinsics");
  return Status::Ok();
}

double SfmMeanFocal(const CameraIntrinsics& intrinsics) { return 0.5 * (intrinsics.fx() + intrinsics.fy()); }

Eigen::Vector2d SfmProject(SfmCameraModel model, const std::vector<double>& params, const Eigen::Vector2d& normalized) {
  Eigen::Vector2d pixel;
  SfmNormalizedToPixel(model, params.data(), normalized.x(), normalized.y(), &pixel.x(), &pixel.y());
  return pixel;
}

Eigen::Vector2d SfmPixelToNormalized(SfmCameraModel model, const std::vector<double>& params,
                                     const Eigen::Vector2d& pixel) {
  double fx, fy, cx, cy;
  switch (model) {
    case SfmCameraModel::kPinhole:
    case SfmCameraModel::kOpenCv:
      fx = params[0], fy = params[1], cx = params[2], cy = params[3];
      break;
    default:
      fx = fy = params[0], cx = params[1], cy = params[2];
      break;
  }
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  if (model == SfmCameraModel::kSimplePinhole || model == SfmCameraModel::kPinhole) return distorted;
  // x_u = x_d - delta(x_u): converges quickly for the mild distortion of
  // real lenses; delta is measured through the forward model itself.
  Eigen::Vector2d undistorted = distorted;
  for (int iteration = 0; iteration < 100; ++iteration) {
    const Eigen::Vector2d reprojected = SfmProject(model, params, undistorted);
    const Eigen::Vector2d delta((reprojected.x() - cx) / fx - undistorted.x(),
                                (reprojected.y() - cy) / fy - undistorted.y());
    const Eigen::Vector2d next = distorted - delta;
    const double step = (next - undistorted).squaredNorm();
    undistorted = next;
    if (step < 1e-20) break;
  }
  return undistorted;
}

}  // namespace viewsphere
