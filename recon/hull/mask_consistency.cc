#include "recon/hull/mask_consistency.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "recon/hull/hull_camera.h"

namespace viewsphere {

Status MaskConsistencyOptions::Check() const {
  if (depth < 2 || depth > 8) return Status(StatusCode::kInvalidArgument, "mask consistency: depth must be in [2, 8]");
  if (!(image_scale > 0.0 && image_scale <= 1.0))
    return Status(StatusCode::kInvalidArgument, "mask consistency: image_scale must be in (0, 1]");
  if (!(max_cut_fraction > 0.0 && max_cut_fraction < 1.0))
    return Status(StatusCode::kInvalidArgument, "mask consistency: max_cut_fraction must be in (0, 1)");
  if (min_other_views < 2) return Status(StatusCode::kInvalidArgument, "mask consistency: min_other_views must be >= 2");
  return Status::Ok();
}

StatusOr<std::vector<MaskConsistency>> CheckMaskConsistency(const std::vector<HullView>& views, const HullBox& box,
                                                            const MaskConsistencyOptions& options) {
  VS_RETURN_IF_ERROR(options.Check());
  VS_RETURN_IF_ERROR(box.Check());
  std::vector<MaskConsistency> result(views.size());
  for (size_t v = 0; v < views.size(); ++v) result[v].name = views[v].name;
  if (static_cast<int>(views.size()) < options.min_other_views + 1) return result;
  std::vector<HullCamera> cameras;
  for (const HullView& view : views) {
    StatusOr<HullCamera> camera = HullCamera::Make(view.camera, view.cam_from_world);
    if (!camera.ok()) return Status(camera.status().code(), view.name + ": " + camera.status().message());
    cameras.push_back(*camera);
  }
  VisualHullOptions hull_options;
  hull_options.max_depth = options.depth;
  for (size_t v = 0; v < views.size(); ++v) {
    std::vector<HullView> others;
    for (size_t k = 0; k < views.size(); ++k)
      if (k != v) others.push_back(views[k]);
    StatusOr<VisualHull> hull = CarveVisualHull(others, box, hull_options);
    VS_RETURN_IF_ERROR(hull.status());
    // The others' hull seen from this shot. cut: of its inside (black cells,
    // which every other view sees entirely as object), the share whose centre
    // this mask calls background. excess: of this mask (at the check's scale),
    // the share no non-white cell's projected disc reaches.
    const HullView& view = views[v];
    const cv::Size small(std::max(1, static_cast<int>(std::lround(view.mask.cols * options.image_scale))),
                         std::max(1, static_cast<int>(std::lround(view.mask.rows * options.image_scale))));
    cv::Mat reached = cv::Mat::zeros(small, CV_8UC1);
    const int cells = 1 << hull->max_depth();
    const double cell = hull->cell_size();
    int64_t inside = 0, cut = 0;
    for (int i = 0; i < cells; ++i)
      for (int j = 0; j < cells; ++j)
        for (int k = 0; k < cells; ++k) {
          const Eigen::Vector3d x = hull->GridToModel(Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5));
          const HullLabel label = hull->LabelAt(x);
          if (label == HullLabel::kWhite) continue;
          Eigen::Vector2d pixel;
          double depth = 0.0;
          if (!cameras[v].Project(x, &pixel, &depth) || depth <= 0.0) continue;
          const int c = static_cast<int>(std::floor(pixel.x())), r = static_cast<int>(std::floor(pixel.y()));
          if (c < 0 || r < 0 || c >= view.mask.cols || r >= view.mask.rows) continue;
          if (label == HullLabel::kBlack) {
            ++inside;
            cut += view.mask.at<uint8_t>(r, c) > 127 ? 0 : 1;
          }
          const double radius = 0.5 * cell * cameras[v].mean_focal() / depth * options.image_scale;
          cv::circle(reached,
                     cv::Point(static_cast<int>(std::floor(pixel.x() * options.image_scale)),
                               static_cast<int>(std::floor(pixel.y() * options.image_scale))),
                     std::max(1, static_cast<int>(std::ceil(radius))), cv::Scalar(255), cv::FILLED);
        }
    if (inside < 8) continue;  // the others' hull does not reach into this shot
    cv::Mat mask;
    cv::resize(view.mask, mask, small, 0, 0, cv::INTER_AREA);
    cv::threshold(mask, mask, 127, 255, cv::THRESH_BINARY);
    const double mask_area = cv::countNonZero(mask);
    MaskConsistency& out = result[v];
    out.checked = true;
    out.cut_fraction = static_cast<double>(cut) / static_cast<double>(inside);
    out.excess_fraction = mask_area > 0.0 ? cv::countNonZero(mask & ~reached) / mask_area : 0.0;
    out.consistent = out.cut_fraction <= options.max_cut_fraction;
  }
  return result;
}

}  // namespace viewsphere
