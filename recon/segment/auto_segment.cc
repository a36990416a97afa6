#include "recon/segment/auto_segment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include <opencv2/imgproc.hpp>

#include "recon/sfm/camera.h"

namespace viewsphere {

Status AutoSegmentOptions::Check() const {
  if (!(box_margin >= 0.0 && box_margin <= 1.0))
    return Status(StatusCode::kInvalidArgument, "the segment box margin must be in [0, 1]");
  if (!(roi_margin >= 0.0 && roi_margin <= 10.0))
    return Status(StatusCode::kInvalidArgument, "the GrabCut region margin must be in [0, 10]");
  if (point_radius_px < 0 || point_radius_px > 50)
    return Status(StatusCode::kInvalidArgument, "the sparse point radius must be in [0, 50] pixels");
  if (!(support_band >= 0.0 && support_band < 0.5) || !(side_band >= 0.0 && side_band < 0.5))
    return Status(StatusCode::kInvalidArgument, "the support and side bands must be in [0, 0.5)");
  if (iterations < 1 || iterations > 50)
    return Status(StatusCode::kInvalidArgument, "the GrabCut iterations must be in [1, 50]");
  if (!(max_hole_fraction >= 0.0 && max_hole_fraction <= 1.0))
    return Status(StatusCode::kInvalidArgument, "the largest hole filled must be a fraction in [0, 1]");
  if (!(point_hull_margin <= 1.0) || min_hull_points < 3)
    return Status(StatusCode::kInvalidArgument,
                  "the point hull margin must be at most 1 (< 0 = off) and the hull needs at least 3 points");
  return Status::Ok();
}

cv::Mat KeepLargestComponent(const cv::Mat& mask, double max_hole_fraction) {
  VS_CHECK(mask.type() == CV_8UC1);
  cv::Mat labels, stats, centroids;
  const int count = cv::connectedComponentsWithStats(mask != 0, labels, stats, centroids, 8, CV_32S);
  int best = 0;
  for (int label = 1; label < count; ++label)
    if (best == 0 || stats.at<int>(label, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = label;
  cv::Mat kept = cv::Mat::zeros(mask.size(), CV_8UC1);
  if (best == 0) return kept;
  kept.setTo(255, labels == best);
  const double largest_hole = max_hole_fraction * stats.at<int>(best, cv::CC_STAT_AREA);
  // Holes: 4-connected background regions that do not reach the border.
  const int holes = cv::connectedComponentsWithStats(kept == 0, labels, stats, centroids, 4, CV_32S);
  for (int label = 1; label < holes; ++label) {
    const int x = stats.at<int>(label, cv::CC_STAT_LEFT), y = stats.at<int>(label, cv::CC_STAT_TOP);
    const int w = stats.at<int>(label, cv::CC_STAT_WIDTH), h = stats.at<int>(label, cv::CC_STAT_HEIGHT);
    const bool touches_border = x == 0 || y == 0 || x + w == mask.cols || y + h == mask.rows;
    if (!touches_border && stats.at<int>(label, cv::CC_STAT_AREA) <= largest_hole) kept.setTo(255, labels == label);
  }
  return kept;
}

std::optional<double> EstimateSupportHeight(const std::vector<Eigen::Vector3d>& points_model,
                                            const ObjectVolume& volume) {
  const Eigen::Vector3d size = volume.box_max - volume.box_min;
  const double bin = 0.02 * size.z();
  const double bottom = volume.box_min.z() - 0.1 * size.z(), middle = volume.box_min.z() + 0.5 * size.z();
  const int bins = static_cast<int>(std::ceil((middle - bottom) / bin));
  std::vector<std::vector<double>> layers(static_cast<size_t>(std::max(bins, 1)));
  int considered = 0;
  for (const Eigen::Vector3d& x_model : points_model) {
    const Eigen::Vector3d o = volume.ToObject(x_model);
    if (o.x() < volume.box_min.x() || o.x() > volume.box_max.x() || o.y() < volume.box_min.y() ||
        o.y() > volume.box_max.y() || o.z() < bottom || o.z() >= middle)
      continue;
    ++considered;
    layers[static_cast<size_t>(std::min(bins - 1, static_cast<int>((o.z() - bottom) / bin)))].push_back(o.z());
  }
  size_t densest = 0;
  for (size_t i = 1; i < layers.size(); ++i)
    if (layers[i].size() > layers[densest].size()) densest = i;
  std::vector<double>& layer = layers[densest];
  if (layer.size() < 30 || 4 * layer.size() < static_cast<size_t>(considered)) return std::nullopt;
  std::nth_element(layer.begin(), layer.begin() + static_cast<std::ptrdiff_t>(layer.size() / 2), layer.end());
  return layer[layer.size() / 2];
}

StatusOr<cv::Mat> AutoSegment(const SegmentView& view, const ObjectVolume& volume, const AutoSegmentOptions& options,
                              AutoSegmentStats* stats) {
  VS_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  AutoSegmentStats local;
  AutoSegmentStats& out = stats ? *stats : local;
  out = AutoSegmentStats();
  const cv::Size size(view.camera.width, view.camera.height);
  if (view.image.type() != CV_8UC3 || view.image.size() != size)
    return Status(StatusCode::kInvalidArgument,
                  view.name + ": the image is " + std::to_string(view.image.cols) + "x" +
                      std::to_string(view.image.rows) + " but its camera is " + std::to_string(size.width) + "x" +
                      std::to_string(size.height) + "; the shot must be the registered image");
  const std::optional<SfmCameraModel> model = SfmCameraModelFromName(view.camera.model);
  if (!model)
    return Status(StatusCode::kUnsupported, view.name + ": camera model " + view.camera.model +
                                                " cannot be projected; undistort the shots first");
  // Model point -> OpenCV pixel (centre of the top-left pixel at (0, 0)).
  auto project = [&](const Eigen::Vector3d& x_model, cv::Point2f* pixel) {
    const Eigen::Vector3d x = view.cam_from_model * x_model;
    if (x.z() <= 1e-9) return false;
    const Eigen::Vector2d uv = SfmProject(*model, view.camera.params, Eigen::Vector2d(x.x() / x.z(), x.y() / x.z()));
    *pixel = cv::Point2f(static_cast<float>(uv.x() - 0.5), static_cast<float>(uv.y() - 0.5));
    return std::isfinite(uv.x()) && std::isfinite(uv.y());
  };

  cv::Mat mask = cv::Mat::zeros(size, CV_8UC1);
  const Eigen::Vector3d box_size = volume.box_max - volume.box_min;
  const Eigen::Vector3d lo = volume.box_min - options.box_margin * box_size;
  const Eigen::Vector3d hi = volume.box_max + options.box_margin * box_size;
  // The box's outline in the shot: its corners in front of the camera, and
  // where its edges cross a near plane (a loose box around a close camera
  // reaches behind it), clamped to a frame around the image so that the
  // polygon's integer vertices stay finite.
  std::vector<Eigen::Vector3d> box_corners;
  for (int k = 0; k < 8; ++k)
    box_corners.push_back(volume.ToModel(
        Eigen::Vector3d((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(), (k & 4) ? hi.z() : lo.z())));
  const double center_depth = (view.cam_from_model * volume.center).z();
  const double near = std::max(1e-6, 0.05 * std::abs(center_depth));
  std::vector<cv::Point2f> corners;
  const float limit_x = 4.0f * static_cast<float>(size.width), limit_y = 4.0f * static_cast<float>(size.height);
  auto add = [&](const Eigen::Vector3d& x_model) {
    cv::Point2f pixel;
    if (!project(x_model, &pixel)) return;
    corners.emplace_back(std::clamp(pixel.x, -limit_x, limit_x), std::clamp(pixel.y, -limit_y, limit_y));
  };
  for (int a = 0; a < 8; ++a) {
    const Eigen::Vector3d xa = view.cam_from_model * box_corners[static_cast<size_t>(a)];
    if (xa.z() >= near) add(box_corners[static_cast<size_t>(a)]);
    for (int bit : {1, 2, 4}) {
      const int b = a | bit;
      if (b == a) continue;
      const Eigen::Vector3d xb = view.cam_from_model * box_corners[static_cast<size_t>(b)];
      if ((xa.z() < near) == (xb.z() < near)) continue;
      const double t = (near - xa.z()) / (xb.z() - xa.z());
      add(box_corners[static_cast<size_t>(a)] +
          t * (box_corners[static_cast<size_t>(b)] - box_corners[static_cast<size_t>(a)]));
    }
  }
  if (corners.size() < 3) {
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return mask;
  }
  std::vector<cv::Point2f> hull_f;
  cv::convexHull(corners, hull_f);
  std::vector<cv::Point> hull;
  for (const cv::Point2f& p : hull_f) hull.emplace_back(cvRound(p.x), cvRound(p.y));
  const cv::Rect box_rect = cv::boundingRect(hull);
  const int grow_x = static_cast<int>(std::ceil(options.roi_margin * box_rect.width));
  const int grow_y = static_cast<int>(std::ceil(options.roi_margin * box_rect.height));
  const cv::Rect roi = cv::Rect(box_rect.x - grow_x, box_rect.y - grow_y, box_rect.width + 2 * grow_x,
                                box_rect.height + 2 * grow_y) &
                       cv::Rect(0, 0, size.width, size.height);
  if (roi.area() == 0 || (box_rect & roi).area() == 0) {
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return mask;
  }
  out.box_seen = true;

  // GrabCut's labels over the whole image, then cut to the region.
  cv::Mat labels(size, CV_8UC1, cv::Scalar(cv::GC_BGD));
  cv::fillConvexPoly(labels, hull, cv::Scalar(cv::GC_PR_FGD));
  const Eigen::Vector3d inner_lo = volume.box_min + options.side_band * box_size;
  const Eigen::Vector3d inner_hi = volume.box_max - options.side_band * box_size;
  const double floor_z = std::isfinite(volume.support_z) ? volume.support_z + options.support_band * box_size.z()
                                                         : -std::numeric_limits<double>::infinity();
  std::vector<cv::Point> seeds;
  for (const Eigen::Vector3d& point : view.points) {
    const Eigen::Vector3d o = volume.ToObject(point);
    if ((o.array() < inner_lo.array()).any() || (o.array() > inner_hi.array()).any() || o.z() <= floor_z) continue;
    cv::Point2f pixel;
    if (!project(point, &pixel)) continue;
    const cv::Point centre(cvRound(pixel.x), cvRound(pixel.y));
    if (roi.contains(centre)) seeds.push_back(centre);
  }
  out.seed_points = static_cast<int>(seeds.size());
  if (options.point_hull_margin >= 0.0 && out.seed_points >= options.min_hull_points) {
    std::vector<cv::Point> point_hull;
    cv::convexHull(seeds, point_hull);
    cv::Mat near_points = cv::Mat::zeros(size, CV_8UC1);
    cv::fillConvexPoly(near_points, point_hull, cv::Scalar(255));
    const int grow = static_cast<int>(std::lround(
        options.point_hull_margin * std::hypot(box_rect.width, box_rect.height)));
    if (grow > 0)
      cv::dilate(near_points, near_points,
                 cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * grow + 1, 2 * grow + 1)));
    labels.setTo(cv::GC_PR_BGD, (labels == cv::GC_PR_FGD) & (near_points == 0));
  }
  for (const cv::Point& centre : seeds)
    cv::circle(labels, centre, options.point_radius_px, cv::Scalar(cv::GC_FGD), cv::FILLED);
  cv::Mat roi_labels = labels(roi).clone();
  // GrabCut needs background samples: a box that fills the region gets its rim as probable background.
  if (cv::countNonZero((roi_labels == cv::GC_BGD) | (roi_labels == cv::GC_PR_BGD)) == 0) {
    cv::rectangle(roi_labels, cv::Rect(0, 0, roi.width, roi.height), cv::Scalar(cv::GC_PR_BGD), 1);
  }
  try {
    cv::Mat background_model, object_model;
    // GrabCut's mixtures start from k-means on OpenCV's thread-local
    // generator: seeded, the same shot gives the same mask.
    cv::theRNG() = cv::RNG(0x5e9);
    cv::grabCut(view.image(roi), roi_labels, cv::Rect(), background_model, object_model, options.iterations,
                cv::GC_INIT_WITH_MASK);
  } catch (const cv::Exception& e) {
    return Status(StatusCode::kInternal, view.name + ": GrabCut failed (" + e.what() + ")");
  }
  mask(roi).setTo(255, (roi_labels == cv::GC_FGD) | (roi_labels == cv::GC_PR_FGD));
  mask = KeepLargestComponent(mask, options.max_hole_fraction);
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return mask;
}

}  // namespace viewsphere
