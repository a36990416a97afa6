#include "recon/segment/mask_iou.h"

#include "capture/status.h"

namespace viewsphere {

double MaskIou(const cv::Mat& a, const cv::Mat& b) {
  VS_CHECK(a.type() == CV_8UC1 && b.type() == CV_8UC1 && a.size() == b.size());
  const cv::Mat object_a = a != 0, object_b = b != 0;
  const int intersection = cv::countNonZero(object_a & object_b);
  const int union_count = cv::countNonZero(object_a | object_b);
  return union_count == 0 ? 1.0 : static_cast<double>(intersection) / union_count;
}

double ObjectFraction(const cv::Mat& mask) {
  if (mask.empty()) return 0.0;
  VS_CHECK(mask.type() == CV_8UC1);
  return static_cast<double>(cv::countNonZero(mask)) / static_cast<double>(mask.total());
}

}  // namespace viewsphere
