// Test helper: images of a calibration board seen by a camera with known
// intrinsics, rendered as exact planar homographies H = K [r1 r2 t].
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/calibration.h"
#include "capture/intrinsics.h"

namespace viewsphere {
namespace testing_util {

// The camera the board views are rendered with (1280x720, principal point
// off centre, slightly non-square pixels).
inline CameraIntrinsics BoardTestCamera() {
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 1280;
  k.height = 720;
  k.params = {1000.0, 1002.0, 652.3, 351.7};
  k.source = "synthetic";
  return k;
}

// Renders `num_views` views of `board` from varied poses (tilts of 15-40
// degrees about both axes, roll, 0.5-0.8 m away, spread over the image),
// supersampled 2x, with Gaussian noise of sigma `noise` gray levels. Every
// view shows the whole board. Deterministic for a given seed.
inline std::vector<cv::Mat> RenderBoardViews(const BoardSpec& board, const CameraIntrinsics& camera, int num_views,
                                             uint64_t seed, double noise = 2.0) {
  constexpr int kSupersample = 2;
  constexpr double kPixelsPerMm = 5.0;
  constexpr int kMargin = 60;  // white border around the board, texture pixels
  const cv::Mat texture = DrawBoard(board, kPixelsPerMm, kMargin);
  const double board_w = (texture.cols - 2 * kMargin) / kPixelsPerMm;
  const double board_h = (texture.rows - 2 * kMargin) / kPixelsPerMm;
  // Texture pixel (u, v) -> board mm, pixel centres at integers, board
  // centred on the origin.
  const cv::Matx33d texture_to_board(1 / kPixelsPerMm, 0, (0.5 - kMargin) / kPixelsPerMm - board_w / 2, 0,
                                     1 / kPixelsPerMm, (0.5 - kMargin) / kPixelsPerMm - board_h / 2, 0, 0, 1);
  const CameraIntrinsics hi = camera.Scaled(camera.width * kSupersample, camera.height * kSupersample);
  const cv::Matx33d K_hi = hi.OpenCvK();
  const cv::Matx33d K = camera.K();

  cv::RNG rng(seed);
  std::vector<cv::Mat> views;
  int attempt = 0;
  while (static_cast<int>(views.size()) < num_views) {
    ++attempt;
    const int i = static_cast<int>(views.size());
    // Alternate tilt signs so the views constrain the focal from all sides.
    const double sx = (i % 2 == 0) ? 1 : -1;
    const double sy = ((i / 2) % 2 == 0) ? 1 : -1;
    const double tilt_x = sx * rng.uniform(15.0, 40.0) * CV_PI / 180;
    const double tilt_y = sy * rng.uniform(15.0, 40.0) * CV_PI / 180;
    const double roll = rng.uniform(-25.0, 25.0) * CV_PI / 180;
    const double z = rng.uniform(500.0, 800.0);
    // Board centre aimed at a point of a 3x3 grid over the image.
    const double u = camera.width * (0.3 + 0.2 * (i % 3)) + rng.uniform(-60.0, 60.0);
    const double v = camera.height * (0.3 + 0.2 * ((i / 3) % 3)) + rng.uniform(-40.0, 40.0);
    cv::Matx33d R_x(1, 0, 0, 0, std::cos(tilt_x), -std::sin(tilt_x), 0, std::sin(tilt_x), std::cos(tilt_x));
    cv::Matx33d R_y(std::cos(tilt_y), 0, std::sin(tilt_y), 0, 1, 0, -std::sin(tilt_y), 0, std::cos(tilt_y));
    cv::Matx33d R_z(std::cos(roll), -std::sin(roll), 0, std::sin(roll), std::cos(roll), 0, 0, 0, 1);
    const cv::Matx33d R = R_z * R_y * R_x;
    const cv::Vec3d t = z * (K.inv() * cv::Vec3d(u, v, 1));
    // Board plane (x, y, 0) -> camera: [r1 r2 t].
    const cv::Matx33d Rt(R(0, 0), R(0, 1), t[0], R(1, 0), R(1, 1), t[1], R(2, 0), R(2, 1), t[2]);
    // Keep only views that show the whole board with room to spare.
    bool inside = true;
    for (double bx : {-board_w / 2 - 6, board_w / 2 + 6}) {
      for (double by : {-board_h / 2 - 6, board_h / 2 + 6}) {
        const cv::Vec3d p = K * (Rt * cv::Vec3d(bx, by, 1));
        const double px = p[0] / p[2], py = p[1] / p[2];
        if (p[2] <= 0 || px < 10 || py < 10 || px > camera.width - 10 || py > camera.height - 10) inside = false;
      }
    }
    if (!inside) {
      if (attempt > 100 * num_views) break;
      continue;
    }
    const cv::Matx33d H = K_hi * Rt * texture_to_board;
    cv::Mat hi_res;
    cv::warpPerspective(texture, hi_res, cv::Mat(H), cv::Size(hi.width, hi.height), cv::INTER_LINEAR,
                        cv::BORDER_CONSTANT, cv::Scalar(110));
    cv::Mat image;
    cv::resize(hi_res, image, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_AREA);
    cv::Mat noisy(image.size(), CV_16SC1);
    rng.fill(noisy, cv::RNG::NORMAL, 0, noise);
    cv::Mat with_noise;
    image.convertTo(with_noise, CV_16SC1);
    with_noise += noisy;
    with_noise.convertTo(image, CV_8UC1);
    views.push_back(image);
  }
  return views;
}

}  // namespace testing_util
}  // namespace viewsphere
