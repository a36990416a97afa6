// COLMAP's dense array files (src/mvs/mat.h, Mat<float>::Read/Write): a text
// header "width&height&channels&" followed by width*height*channels float32
// values, little-endian, channel-planar (index = (c * height + row) * width + col).
// Depth maps have one channel (camera z, 0 = no depth), normal maps three
// (unit normal in the camera frame, facing the camera).
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "capture/status.h"

namespace viewsphere {

// Writes a CV_32FC1..CV_32FC4 matrix atomically (temp file + rename).
// kInvalidArgument for another type or an empty matrix, kIoError naming the file.
Status WriteColmapArray(const std::string& path, const cv::Mat& mat);

// Reads a file written by COLMAP (or by WriteColmapArray) into a CV_32FC<channels>
// matrix. kNotFound when missing, kCorrupt naming the file for a bad header or
// a size that does not match the header.
StatusOr<cv::Mat> ReadColmapArray(const std::string& path);

}  // namespace viewsphere
