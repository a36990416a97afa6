// How close a mask is to another: the figures the segment tests and
// benchmark report against the renderer's ground-truth masks.
#pragma once

#include <opencv2/core.hpp>

namespace viewsphere {

// Intersection over union of the object pixels (non-zero) of two CV_8UC1
// masks of the same size; 1 when neither has any.
double MaskIou(const cv::Mat& a, const cv::Mat& b);

// Share of a CV_8UC1 mask's pixels that are object (non-zero); 0 for an empty mat.
double ObjectFraction(const cv::Mat& mask);

}  // namespace viewsphere
