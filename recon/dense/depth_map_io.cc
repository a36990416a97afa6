#include "recon/dense/depth_map_io.h"

#include "capture/durable_file.h"

#include <bit>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <vector>

namespace viewsphere {
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little, "COLMAP arrays are little-endian; add byte swapping");

Status WriteColmapArray(const std::string& path, const cv::Mat& mat) {
  if (mat.empty() || mat.depth() != CV_32F || mat.channels() > 4)
    return Status(StatusCode::kInvalidArgument, path + ": only non-empty CV_32FC1..4 matrices can be written");
  const int width = mat.cols, height = mat.rows, channels = mat.channels();
  std::vector<cv::Mat> planes;
  cv::split(mat, planes);
  return WriteFileDurably(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Status(StatusCode::kIoError, tmp + ": cannot open for writing; check the folder and free space");
    out << width << "&" << height << "&" << channels << "&";
    for (const cv::Mat& plane : planes)
      for (int row = 0; row < height; ++row)
        out.write(reinterpret_cast<const char*>(plane.ptr<float>(row)), static_cast<std::streamsize>(width * sizeof(float)));
    if (!out.flush()) return Status(StatusCode::kIoError, tmp + ": write failed; check free space");
    return Status::Ok();
  });
}

StatusOr<cv::Mat> ReadColmapArray(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(StatusCode::kNotFound, path + ": no such depth/normal map");
  long long width = 0, height = 0, channels = 0;
  char sep[3] = {0, 0, 0};
  in >> width >> sep[0] >> height >> sep[1] >> channels >> sep[2];
  if (!in || sep[0] != '&' || sep[1] != '&' || sep[2] != '&' || width <= 0 || height <= 0 || channels <= 0 ||
      channels > 4 || width > 100000 || height > 100000)
    return Status(StatusCode::kCorrupt, path + ": not a COLMAP array (header must be \"width&height&channels&\")");
  const std::streampos data_begin = in.tellg();
  in.seekg(0, std::ios::end);
  const long long data_bytes = static_cast<long long>(in.tellg() - data_begin);
  const long long expected = width * height * channels * static_cast<long long>(sizeof(float));
  if (data_bytes != expected)
    return Status(StatusCode::kCorrupt, path + ": " + std::to_string(data_bytes) + " data bytes, the header (" +
                                            std::to_string(width) + "x" + std::to_string(height) + "x" +
                                            std::to_string(channels) + ") needs " + std::to_string(expected));
  in.seekg(data_begin);
  std::vector<cv::Mat> planes(static_cast<size_t>(channels));
  for (cv::Mat& plane : planes) {
    plane.create(static_cast<int>(height), static_cast<int>(width), CV_32F);
    for (int row = 0; row < plane.rows; ++row)
      in.read(reinterpret_cast<char*>(plane.ptr<float>(row)), static_cast<std::streamsize>(width * sizeof(float)));
  }
  if (!in) return Status(StatusCode::kCorrupt, path + ": truncated data");
  cv::Mat out;
  cv::merge(planes, out);
  return out;
}

}  // namespace viewsphere
