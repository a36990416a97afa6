#include "recon/segment/auto_segment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <random>

#include <Eigen/Eigenvalues>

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
  if (background_point_radius_px > 50)
    return Status(StatusCode::kInvalidArgument, "the background point radius must be at most 50 pixels (< 0 = off)");
  if (!(table_band >= 0.0 && table_band < 0.5))
    return Status(StatusCode::kInvalidArgument, "the table band must be in [0, 0.5)");
  if (!(search_margin >= 0.0 && search_margin <= 5.0))
    return Status(StatusCode::kInvalidArgument, "the search margin must be in [0, 5]");
  if (carve_resolution < 8 || carve_resolution > 512 || !(carve_agreement > 0.0 && carve_agreement <= 1.0) ||
      carve_min_views < 1 || !(carve_min_seen >= 0.0 && carve_min_seen <= 1.0) ||
      !(carve_shrink_voxels >= 0.0 && carve_shrink_voxels <= 10.0))
    return Status(StatusCode::kInvalidArgument,
                  "the carve needs a resolution in [8, 512], an agreement in (0, 1], at least one view, a seen "
                  "fraction in [0, 1] and a shrink in [0, 10] voxels");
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

std::optional<Eigen::Vector4d> FitSupportPlane(const std::vector<Eigen::Vector3d>& points_model,
                                               const ObjectVolume& volume, double search_margin) {
  const Eigen::Vector3d size = volume.box_max - volume.box_min;
  const Eigen::Vector3d lo = volume.box_min - search_margin * size, hi = volume.box_max + search_margin * size;
  const double middle = 0.5 * (lo.z() + hi.z());
  std::vector<Eigen::Vector3d> candidates;  // object frame
  for (const Eigen::Vector3d& x_model : points_model) {
    const Eigen::Vector3d o = volume.ToObject(x_model);
    if ((o.array() >= lo.array()).all() && (o.array() <= hi.array()).all() && o.z() < middle) candidates.push_back(o);
  }
  if (candidates.size() < 30) return std::nullopt;
  const double tolerance = 0.01 * size.z();
  const double min_level = std::cos(30.0 * M_PI / 180.0);
  // Seeded: the same points give the same plane.
  std::mt19937 random(0x7ab1e);
  std::uniform_int_distribution<size_t> pick(0, candidates.size() - 1);
  auto inliers_of = [&](const Eigen::Vector3d& n, double d, std::vector<Eigen::Vector3d>* inliers) {
    size_t count = 0;
    for (const Eigen::Vector3d& o : candidates)
      if (std::abs(n.dot(o) + d) <= tolerance) {
        ++count;
        if (inliers) inliers->push_back(o);
      }
    return count;
  };
  Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
  double best_d = 0.0;
  size_t best = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d &a = candidates[pick(random)], &b = candidates[pick(random)], &c = candidates[pick(random)];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-12) continue;
    n.normalize();
    if (n.z() < 0.0) n = -n;
    if (n.z() < min_level) continue;
    const size_t count = inliers_of(n, -n.dot(a), nullptr);
    if (count > best) best = count, best_n = n, best_d = -n.dot(a);
  }
  if (best < 30 || 4 * best < candidates.size()) return std::nullopt;
  // Least squares on the inliers, twice (the second with the refined plane's inliers).
  for (int round = 0; round < 2; ++round) {
    std::vector<Eigen::Vector3d> inliers;
    inliers_of(best_n, best_d, &inliers);
    if (inliers.size() < 3) break;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& o : inliers) mean += o;
    mean /= static_cast<double>(inliers.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& o : inliers) scatter += (o - mean) * (o - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
    Eigen::Vector3d n = solver.eigenvectors().col(0);
    if (n.z() < 0.0) n = -n;
    best_n = n;
    best_d = -n.dot(mean);
  }
  // Object frame -> model: n_model = R n, d_model = d - n_model . center.
  const Eigen::Vector3d n_model = volume.model_from_object * best_n;
  return Eigen::Vector4d(n_model.x(), n_model.y(), n_model.z(), best_d - n_model.dot(volume.center));
}

namespace {

// The support plane a shot's guess uses: the given one, else z = support_z of
// the object frame, else none.
std::optional<Eigen::Vector4d> SupportPlaneOf(const ObjectVolume& volume,
                                              const std::optional<Eigen::Vector4d>& support_plane) {
  if (support_plane) return support_plane;
  if (!std::isfinite(volume.support_z)) return std::nullopt;
  const Eigen::Vector3d n = volume.model_from_object.col(2);
  return Eigen::Vector4d(n.x(), n.y(), n.z(), -(n.dot(volume.center) + volume.support_z));
}

}  // namespace

StatusOr<cv::Mat> AutoSegment(const SegmentView& view, const ObjectVolume& volume, const AutoSegmentOptions& options,
                              AutoSegmentStats* stats, const std::optional<Eigen::Vector4d>& support_plane,
                              double search_margin) {
  VS_RETURN_IF_ERROR(options.Check());
  if (!(search_margin >= 0.0 && search_margin <= 5.0))
    return Status(StatusCode::kInvalidArgument, "the search margin must be in [0, 5]");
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
  const double center_depth = (view.cam_from_model * volume.center).z();
  const double near = std::max(1e-6, 0.05 * std::abs(center_depth));
  const float limit_x = 4.0f * static_cast<float>(size.width), limit_y = 4.0f * static_cast<float>(size.height);
  // The outline in the shot of the object-frame box [lo, hi]: its corners in
  // front of the camera, and where its edges cross a near plane (a loose box
  // around a close camera reaches behind it), clamped to a frame around the
  // image so that the polygon's integer vertices stay finite. Empty when
  // under 3 such points.
  auto outline = [&](const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    std::vector<Eigen::Vector3d> box_corners;
    for (int k = 0; k < 8; ++k)
      box_corners.push_back(volume.ToModel(
          Eigen::Vector3d((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(), (k & 4) ? hi.z() : lo.z())));
    std::vector<cv::Point2f> corners;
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
    std::vector<cv::Point> hull;
    if (corners.size() < 3) return hull;
    std::vector<cv::Point2f> hull_f;
    cv::convexHull(corners, hull_f);
    for (const cv::Point2f& p : hull_f) hull.emplace_back(cvRound(p.x), cvRound(p.y));
    return hull;
  };
  const Eigen::Vector3d lo = volume.box_min - options.box_margin * box_size;
  const Eigen::Vector3d hi = volume.box_max + options.box_margin * box_size;
  const Eigen::Vector3d search_lo = volume.box_min - std::max(search_margin, options.box_margin) * box_size;
  const Eigen::Vector3d search_hi = volume.box_max + std::max(search_margin, options.box_margin) * box_size;
  const std::vector<cv::Point> hull = outline(lo, hi);
  const std::vector<cv::Point> search_hull = search_margin > options.box_margin ? outline(search_lo, search_hi) : hull;
  if (hull.empty() || search_hull.empty()) {
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return mask;
  }
  const cv::Rect box_rect = cv::boundingRect(hull), search_rect = cv::boundingRect(search_hull);
  const int grow_x = static_cast<int>(std::ceil(options.roi_margin * box_rect.width));
  const int grow_y = static_cast<int>(std::ceil(options.roi_margin * box_rect.height));
  const cv::Rect roi = (cv::Rect(box_rect.x - grow_x, box_rect.y - grow_y, box_rect.width + 2 * grow_x,
                                 box_rect.height + 2 * grow_y) |
                        search_rect) &
                       cv::Rect(0, 0, size.width, size.height);
  if (roi.area() == 0 || (box_rect & roi).area() == 0) {
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return mask;
  }
  out.box_seen = true;

  // GrabCut's labels over the whole image, then cut to the region.
  cv::Mat labels(size, CV_8UC1, cv::Scalar(cv::GC_BGD));
  if (search_hull != hull) cv::fillConvexPoly(labels, search_hull, cv::Scalar(cv::GC_PR_BGD));
  cv::fillConvexPoly(labels, hull, cv::Scalar(cv::GC_PR_FGD));
  const Eigen::Vector3d inner_lo = volume.box_min + options.side_band * box_size;
  const Eigen::Vector3d inner_hi = volume.box_max - options.side_band * box_size;
  // Heights above the support, model units; -inf everywhere without one.
  const std::optional<Eigen::Vector4d> plane = SupportPlaneOf(volume, support_plane);
  auto height = [&](const Eigen::Vector3d& x_model) {
    return plane ? plane->head<3>().dot(x_model) + (*plane)[3] : std::numeric_limits<double>::infinity();
  };
  const double floor_height = options.support_band * box_size.z();
  const double table_height = options.table_band * box_size.z();
  std::vector<cv::Point> seeds, background;
  for (const Eigen::Vector3d& point : view.points) {
    const Eigen::Vector3d o = volume.ToObject(point);
    const double h = height(point);
    const bool outside = (o.array() < search_lo.array()).any() || (o.array() > search_hi.array()).any();
    const bool object = (o.array() >= inner_lo.array()).all() && (o.array() <= inner_hi.array()).all() &&
                        h > floor_height;
    if (!object && !outside && h > table_height) continue;
    cv::Point2f pixel;
    if (!project(point, &pixel)) continue;
    const cv::Point centre(cvRound(pixel.x), cvRound(pixel.y));
    if (!roi.contains(centre)) continue;
    (object ? seeds : background).push_back(centre);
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
  if (options.background_point_radius_px >= 0)
    for (const cv::Point& centre : background)
      cv::circle(labels, centre, options.background_point_radius_px, cv::Scalar(cv::GC_BGD), cv::FILLED);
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

StatusOr<AutoSegmentResult> AutoSegmentShots(const std::vector<SegmentView>& views, const ObjectVolume& volume,
                                             const std::optional<Eigen::Vector4d>& support_plane,
                                             const AutoSegmentOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  AutoSegmentResult result;
  result.volume = volume;
  result.shots.resize(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    StatusOr<cv::Mat> mask =
        AutoSegment(views[v], volume, options, &result.shots[v], support_plane, options.search_margin);
    if (!mask.ok()) return mask.status();
    result.masks.push_back(std::move(*mask));
  }
  if (views.empty()) return result;

  // The carve: voxel centres of the widened box, above the support, that the
  // first-round masks agree on.
  const Eigen::Vector3d box_size = volume.box_max - volume.box_min;
  const Eigen::Vector3d lo = volume.box_min - options.search_margin * box_size;
  const Eigen::Vector3d extent = (1.0 + 2.0 * options.search_margin) * box_size;
  const double voxel = extent.maxCoeff() / options.carve_resolution;
  const Eigen::Vector3i cells = (extent / voxel).array().ceil().cast<int>().max(1);
  const std::optional<Eigen::Vector4d> plane = SupportPlaneOf(volume, support_plane);
  std::vector<std::optional<SfmCameraModel>> models;
  for (const SegmentView& view : views) models.push_back(SfmCameraModelFromName(view.camera.model));
  const size_t count = static_cast<size_t>(cells.x()) * cells.y() * cells.z();
  auto index = [&](int x, int y, int z) { return (static_cast<size_t>(z) * cells.y() + y) * cells.x() + x; };
  const double min_seen = options.carve_min_seen * static_cast<double>(views.size());
  std::vector<uint8_t> kept(count, 0);
  for (int z = 0; z < cells.z(); ++z)
    for (int y = 0; y < cells.y(); ++y)
      for (int x = 0; x < cells.x(); ++x) {
        const Eigen::Vector3d x_model = volume.ToModel(lo + voxel * Eigen::Vector3d(x + 0.5, y + 0.5, z + 0.5));
        if (plane && plane->head<3>().dot(x_model) + (*plane)[3] < 0.0) continue;
        int seen = 0, inside = 0;
        for (size_t v = 0; v < views.size(); ++v) {
          if (!models[v]) continue;
          const Eigen::Vector3d xc = views[v].cam_from_model * x_model;
          if (xc.z() <= 1e-9) continue;
          const Eigen::Vector2d uv =
              SfmProject(*models[v], views[v].camera.params, Eigen::Vector2d(xc.x() / xc.z(), xc.y() / xc.z()));
          const int c = static_cast<int>(std::floor(uv.x())), r = static_cast<int>(std::floor(uv.y()));
          if (!(c >= 0 && r >= 0 && c < result.masks[v].cols && r < result.masks[v].rows)) continue;
          ++seen;
          inside += result.masks[v].at<uint8_t>(r, c) != 0;
        }
        kept[index(x, y, z)] = seen >= options.carve_min_views && seen >= min_seen &&
                               inside >= options.carve_agreement * seen;
      }
  // The largest 26-connected component of the kept voxels.
  std::vector<int> component(count, -1);
  int best = -1, best_size = 0;
  std::vector<size_t> stack;
  for (size_t i = 0; i < count; ++i) {
    if (!kept[i] || component[i] >= 0) continue;
    const int label = static_cast<int>(i);
    int members = 0;
    stack.assign(1, i);
    component[i] = label;
    while (!stack.empty()) {
      const size_t j = stack.back();
      stack.pop_back();
      ++members;
      const int x = static_cast<int>(j % cells.x()), y = static_cast<int>((j / cells.x()) % cells.y()),
                z = static_cast<int>(j / (static_cast<size_t>(cells.x()) * cells.y()));
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = x + dx, ny = y + dy, nz = z + dz;
            if (nx < 0 || ny < 0 || nz < 0 || nx >= cells.x() || ny >= cells.y() || nz >= cells.z()) continue;
            const size_t k = index(nx, ny, nz);
            if (kept[k] && component[k] < 0) component[k] = label, stack.push_back(k);
          }
    }
    if (members > best_size) best_size = members, best = label;
  }
  if (best < 0) return result;
  Eigen::Vector3d carved_min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d carved_max = -carved_min;
  for (size_t i = 0; i < count; ++i) {
    if (component[i] != best) continue;
    const Eigen::Vector3d corner =
        lo + voxel * Eigen::Vector3d(static_cast<double>(i % cells.x()), static_cast<double>((i / cells.x()) % cells.y()),
                                     static_cast<double>(i / (static_cast<size_t>(cells.x()) * cells.y())));
    carved_min = carved_min.cwiseMin(corner);
    carved_max = carved_max.cwiseMax(corner + Eigen::Vector3d::Constant(voxel));
  }
  ObjectVolume refined = volume;
  // Shrunk, but never past its middle (a box stays a box).
  const Eigen::Vector3d shrink =
      (Eigen::Vector3d::Constant(options.carve_shrink_voxels * voxel)).cwiseMin(0.25 * (carved_max - carved_min));
  refined.box_min = carved_min + shrink;
  refined.box_max = carved_max - shrink;
  std::vector<cv::Mat> masks;
  std::vector<AutoSegmentStats> shots(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    StatusOr<cv::Mat> mask = AutoSegment(views[v], refined, options, &shots[v], support_plane, 0.0);
    if (!mask.ok()) return mask.status();
    masks.push_back(std::move(*mask));
  }
  result.masks = std::move(masks);
  result.shots = std::move(shots);
  result.volume = refined;
  result.box_from_masks = true;
  result.carved_voxels = best_size;
  return result;
}

}  // namespace viewsphere
